add_library(ct_pipeline concept_tree.cc)
target_link_libraries(ct_pipeline PUBLIC ct_concept ct_tree ct_model ct_model_proto Eigen3::Eigen)
