find_package(benchmark REQUIRED)

add_executable(ply_bench ply_bench.cc)
target_link_libraries(ply_bench PRIVATE meshloc::mesh benchmark::benchmark)
meshloc_set_warnings(ply_bench)

# render_bench: our renderers against a bare rtcIntersect1/16 loop (one core).
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE meshloc::render benchmark::benchmark)
meshloc_set_warnings(render_bench)

# pose_bench: LO-RANSAC versus OpenCV's solvePnPRansac (OpenCV only here, never
# in the libraries). Debian's libopencv-*-dev ship no CMake package without
# libopencv-dev, so fall back to the libraries and headers directly.
find_package(OpenCV QUIET COMPONENTS core calib3d)
if(OpenCV_FOUND)
  set(MESHLOC_OPENCV_LIBS opencv_core opencv_calib3d)
else()
  find_path(MESHLOC_OPENCV_INCLUDE opencv2/calib3d.hpp PATH_SUFFIXES opencv4 REQUIRED)
  find_library(MESHLOC_OPENCV_CORE opencv_core REQUIRED)
  find_library(MESHLOC_OPENCV_CALIB3D opencv_calib3d REQUIRED)
  add_library(meshloc_bench_opencv INTERFACE)
  target_include_directories(meshloc_bench_opencv SYSTEM INTERFACE ${MESHLOC_OPENCV_INCLUDE})
  target_link_libraries(meshloc_bench_opencv INTERFACE ${MESHLOC_OPENCV_CALIB3D} ${MESHLOC_OPENCV_CORE})
  set(MESHLOC_OPENCV_LIBS meshloc_bench_opencv)
endif()
add_executable(pose_bench pose_bench.cc)
target_link_libraries(pose_bench PRIVATE meshloc::loc ${MESHLOC_OPENCV_LIBS})
meshloc_set_warnings(pose_bench)

# simplify_bench: meshloc's simplifier against meshoptimizer, CGAL edge_collapse
# (Lindstrom-Turk, Garland-Heckbert) and OpenMesh's Decimater.
find_package(meshoptimizer REQUIRED)
find_package(OpenMesh REQUIRED)
add_executable(simplify_bench simplify_bench.cc)
target_link_libraries(simplify_bench PRIVATE meshloc::mesh meshoptimizer::meshoptimizer CGAL::CGAL OpenMeshCore OpenMeshTools)
target_compile_definitions(simplify_bench PRIVATE MESHLOC_TESTDATA_DIR="${CMAKE_BINARY_DIR}/testdata")
meshloc_set_warnings(simplify_bench)
# GCC 12 flags an Eigen copy inlined from CGAL 5.5's Garland-Heckbert policies.
target_compile_options(simplify_bench PRIVATE -Wno-maybe-uninitialized)

# texture_bench: ml-texture's held-out PSNR against vertex colors and the ground truth.
add_executable(texture_bench texture_bench.cc)
target_link_libraries(texture_bench PRIVATE meshloc::render)
meshloc_set_warnings(texture_bench)

# matching_bench: MatchFeatures against cv::BFMatcher knnMatch + ratio + mutual.
add_executable(matching_bench matching_bench.cc)
target_link_libraries(matching_bench PRIVATE meshloc::loc meshloc_opencv_features2d)
meshloc_set_warnings(matching_bench)

# localize_bench: end-to-end queries per second and time per phase (SIFT,
# VLAD, h5 reads, matching, lifting, strategy, RANSAC, PA); cv::BFMatcher anchor.
add_executable(localize_bench localize_bench.cc)
target_link_libraries(localize_bench PRIVATE meshloc::loc meshloc_opencv_features2d)
meshloc_set_warnings(localize_bench)

# poisson_bench: ml-poisson native vs colmap poisson_mesher (runs the tools).
add_executable(poisson_bench poisson_bench.cc)
target_link_libraries(poisson_bench PRIVATE meshloc::mesh CGAL::CGAL)
meshloc_set_warnings(poisson_bench)
add_dependencies(poisson_bench ml-poisson)
