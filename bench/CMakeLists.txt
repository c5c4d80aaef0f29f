find_package(benchmark REQUIRED)

add_executable(ply_bench ply_bench.cc)
target_link_libraries(ply_bench PRIVATE meshloc::mesh benchmark::benchmark)
meshloc_set_warnings(ply_bench)
