# Benchmarks (Google Benchmark). They are built, not run, by scripts/test.sh;
# scripts/bench.sh runs them beside the Python peers.
ct_add_children(${CMAKE_CURRENT_SOURCE_DIR})
add_executable(tree_bench tree_bench.cc)
target_link_libraries(tree_bench PRIVATE ct_tree benchmark::benchmark)
add_executable(concept_layer_bench concept_layer_bench.cc)
target_link_libraries(concept_layer_bench PRIVATE ct_concept benchmark::benchmark)
