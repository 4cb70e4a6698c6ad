# scripts/demo.sh --quick (the README's main command) on the built binaries, about a minute.
if(TARGET ctree AND TARGET sim_controller AND TARGET gateway_service)
  add_test(NAME demo_quick_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/demo_quick_test.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
            ${CT_REFERENCE_PYTHON})
  set_tests_properties(demo_quick_test PROPERTIES LABELS "service;cli" TIMEOUT 600 COST 90)
endif()
# The pretrained-encoder path of the same demo, whenever the shared models are present
# (../shared/models/mobilenetv2-12-int8.onnx; a fresh clone without them skips it). The quick
# form (2 training episodes, 300 concept-layer steps) checks the path end to end and prints its
# completion rate and path-concept margin; the full form's figures are in docs/RESULTS.md.
set(CT_DEMO_ONNX_MODEL ${CT_SHARED_DIR}/models/mobilenetv2-12-int8.onnx)
if(TARGET ctree AND TARGET sim_controller AND TARGET gateway_service AND EXISTS ${CT_DEMO_ONNX_MODEL})
  add_test(NAME demo_quick_onnx_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/demo_quick_test.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
            ${CT_REFERENCE_PYTHON} ${CT_DEMO_ONNX_MODEL} 0)
  set_tests_properties(demo_quick_onnx_test PROPERTIES LABELS "service;cli" TIMEOUT 900 COST 170)
endif()
