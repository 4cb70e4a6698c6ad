add_library(ct_pipeline concept_tree.cc encoder_record.cc frames.cc training_data.cc)
target_link_libraries(ct_pipeline PUBLIC ct_concept ct_tree ct_model ct_model_proto ct_proto ct_image ct_encoder ct_metrics ct_util
  Eigen3::Eigen ${OpenCV_LIBS})
