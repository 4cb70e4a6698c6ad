add_library(ct_model model_file.cc path_confidence.cc)
target_link_libraries(ct_model PUBLIC ct_tree ct_model_proto ct_proto ct_util)
