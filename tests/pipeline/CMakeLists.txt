ct_add_test(NAME pipeline_concept_tree_test SOURCES concept_tree_test.cc training_data_test.cc LIBS ct_pipeline LABELS "unit")
# The encoder record of a model file; writes the tiny ONNX model of tests/encoder at test time.
ct_add_test(NAME pipeline_encoder_record_test SOURCES encoder_record_test.cc ../encoder/test_models.cc
  LIBS ct_pipeline absl::str_format LABELS "unit")
if(TARGET pipeline_encoder_record_test)
  target_compile_definitions(pipeline_encoder_record_test PRIVATE
    CT_ENCODER_TEST_DIR="${CMAKE_SOURCE_DIR}/tests/encoder"
    CT_ENCODER_TEST_PYTHON="${CT_REFERENCE_PYTHON}"
    CT_ENCODER_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}"
    CT_ENCODER_TEST_SHARED_DIR="${CT_SHARED_DIR}")
endif()
