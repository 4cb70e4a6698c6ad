# Benchmarks (Google Benchmark). scripts/test.sh builds them; README "Benchmarks" runs them
# (tree_bench beside sklearn on the same data).
add_executable(tree_bench tree_bench.cc)
target_link_libraries(tree_bench PRIVATE ct_tree benchmark::benchmark)
add_executable(concept_layer_bench concept_layer_bench.cc)
target_link_libraries(concept_layer_bench PRIVATE ct_concept benchmark::benchmark)
add_executable(perception_bench perception_bench.cc)
target_link_libraries(perception_bench PRIVATE ct_sim ct_image ct_encoder benchmark::benchmark)
add_executable(onnx_bench onnx_bench.cc)
target_link_libraries(onnx_bench PRIVATE opencv_core opencv_dnn benchmark::benchmark)
