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
# matching_bench: MatchFeatures against cv::BFMatcher knnMatch + ratio + mutual.
add_executable(matching_bench matching_bench.cc)
target_link_libraries(matching_bench PRIVATE meshloc::loc meshloc_opencv_features2d)
meshloc_set_warnings(matching_bench)
