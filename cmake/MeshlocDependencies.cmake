# The third-party packages meshloc's libraries link, all from Debian's archive
# (`make deps` installs them). Included by the top-level CMakeLists.txt and by
# the installed meshlocConfig.cmake, so consumers of find_package(meshloc)
# resolve the same imported targets. Packages only the tests, benchmarks or
# tools use are found where they are used, not here.
include(CMakeFindDependencyMacro)

macro(meshloc_find name)
  if(MESHLOC_FIND_FOR_CONSUMER)
    find_dependency(${name} ${ARGN})
  else()
    find_package(${name} ${ARGN} REQUIRED)
  endif()
endmacro()

meshloc_find(Eigen3 3.3 NO_MODULE)
meshloc_find(TBB)
meshloc_find(nlohmann_json 3)
meshloc_find(CLI11)
meshloc_find(spdlog)
meshloc_find(draco)
meshloc_find(OpenImageIO)
meshloc_find(OpenEXR 3)
meshloc_find(embree 3)
# CGAL (header-only with GMP/MPFR): AABB trees and isotropic remeshing in
# libmesh/mesh_distance.cc and remesh.cc. Its package prepends its own Find
# modules (FindOpenMesh, ...) to CMAKE_MODULE_PATH, which would shadow other
# packages' configs; restore the path after it.
set(MESHLOC_MODULE_PATH_BEFORE_CGAL "${CMAKE_MODULE_PATH}")
meshloc_find(CGAL)
set(CMAKE_MODULE_PATH "${MESHLOC_MODULE_PATH_BEFORE_CGAL}")

find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::xxhash)
  pkg_check_modules(xxhash REQUIRED IMPORTED_TARGET GLOBAL libxxhash)
endif()

# SQLite (COLMAP's database for the SfM baseline, libloc/sfm_baseline.cc).
meshloc_find(SQLite3)

# HDF5 (hloc's features.h5 / matches.h5 in libloc/feature_io.cc), C API,
# through pkg-config: FindHDF5's C component needs the C language enabled,
# which a C++-only consumer of find_package(meshloc) does not have. The tests
# (build tree only) write HDF5 fixtures through FindHDF5's hdf5::hdf5.
if(NOT TARGET PkgConfig::hdf5)
  pkg_check_modules(hdf5 REQUIRED IMPORTED_TARGET GLOBAL hdf5)
endif()
if(NOT MESHLOC_FIND_FOR_CONSUMER)
  find_package(HDF5 REQUIRED COMPONENTS C)
endif()

# OpenCV's features2d (SIFT in libloc/sift.cc). Debian's libopencv-*-dev ship
# no CMake package without the libopencv-dev metapackage, so the libraries
# are found directly and wrapped in one imported target.
if(NOT TARGET meshloc_opencv_features2d)
  find_path(MESHLOC_OPENCV_INCLUDE_DIR opencv2/features2d.hpp PATH_SUFFIXES opencv4 REQUIRED)
  find_library(MESHLOC_OPENCV_FEATURES2D_LIB opencv_features2d REQUIRED)
  find_library(MESHLOC_OPENCV_IMGPROC_LIB opencv_imgproc REQUIRED)
  find_library(MESHLOC_OPENCV_CORE_LIB opencv_core REQUIRED)
  add_library(meshloc_opencv_features2d INTERFACE IMPORTED GLOBAL)
  set_target_properties(meshloc_opencv_features2d PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${MESHLOC_OPENCV_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${MESHLOC_OPENCV_FEATURES2D_LIB};${MESHLOC_OPENCV_IMGPROC_LIB};${MESHLOC_OPENCV_CORE_LIB}")
endif()
