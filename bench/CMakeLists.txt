find_package(benchmark REQUIRED)

add_executable(ply_bench ply_bench.cc)
target_link_libraries(ply_bench PRIVATE meshloc::mesh benchmark::benchmark)
meshloc_set_warnings(ply_bench)

# render_bench: our renderers against a bare rtcIntersect1/16 loop (one core).
add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE meshloc::render benchmark::benchmark)
meshloc_set_warnings(render_bench)
