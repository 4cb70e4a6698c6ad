# Encoder tests. The ONNX tests write their small models at test time with
# ${CT_REFERENCE_PYTHON} + python3-onnx (make_test_models.py) into the build dir.
# Compile-time defaults for what the tests otherwise read from the environment
# (CT_PYTHON, CT_BINARY_DIR, CT_SHARED_DIR), so a plain run of the binary works.
set(_encoder_test_defs
  CT_ENCODER_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  CT_ENCODER_TEST_PYTHON="${CT_REFERENCE_PYTHON}"
  CT_ENCODER_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}"
  CT_ENCODER_TEST_SHARED_DIR="${CT_SHARED_DIR}")

ct_add_test(NAME classic_encoder_test
  SOURCES classic_encoder_test.cc scenes.cc
  LIBS ct_encoder ct_image opencv_imgproc
  LABELS unit)
ct_add_test(NAME onnx_encoder_test
  SOURCES onnx_encoder_test.cc scenes.cc test_models.cc
  LIBS ct_encoder ct_image opencv_imgproc opencv_dnn absl::str_format Threads::Threads
  LABELS unit)
ct_add_test(NAME encoder_factory_test
  SOURCES encoder_factory_test.cc test_models.cc
  LIBS ct_encoder absl::str_format
  LABELS unit)
# ResNet-18 exported with Debian's python3-torch, checked against torch and trained / served.
ct_add_test(NAME resnet18_torch_test
  SOURCES resnet18_torch_test.cc scenes.cc test_models.cc
  LIBS ct_pipeline ct_encoder ct_image opencv_imgproc absl::str_format
  LABELS unit)
if(CT_BUILD_TESTS)
  foreach(t onnx_encoder_test encoder_factory_test resnet18_torch_test)
    target_compile_definitions(${t} PRIVATE ${_encoder_test_defs})
  endforeach()

  # scripts/export_resnet18.py's Identity folding, checked with python3-onnx.
  add_test(NAME encoder_fold_identity_py
    COMMAND ${CT_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/fold_identity_test.py)
  set_tests_properties(encoder_fold_identity_py PROPERTIES LABELS unit)
endif()
