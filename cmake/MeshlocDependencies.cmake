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

find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::xxhash)
  pkg_check_modules(xxhash REQUIRED IMPORTED_TARGET GLOBAL libxxhash)
endif()
