add_library(ct_pipeline concept_tree.cc frames.cc)
target_link_libraries(ct_pipeline PUBLIC ct_concept ct_tree ct_model ct_model_proto ct_proto ct_image ct_encoder
  Eigen3::Eigen ${OpenCV_LIBS})
