# A consumer project that links the installed libraries through
# find_package(meshloc); built by tests/package/check_package.sh.
cmake_minimum_required(VERSION 3.22)
project(meshloc_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(meshloc 0.1 REQUIRED)
add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE meshloc::mesh meshloc::render meshloc::loc)
