# Every third-party package meshloc builds against, all from Debian's archive
# (`make deps` installs them). Included by the top-level CMakeLists.txt and by
# the installed meshlocConfig.cmake, so consumers of find_package(meshloc)
# resolve the same imported targets.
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
meshloc_find(OpenMesh)
meshloc_find(CGAL)
meshloc_find(HDF5 COMPONENTS C)

find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::xxhash)
  pkg_check_modules(xxhash REQUIRED IMPORTED_TARGET GLOBAL libxxhash)
endif()
