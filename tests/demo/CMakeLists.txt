# scripts/demo.sh --quick (the README's main command) on the built binaries, about a minute.
if(TARGET ctree AND TARGET sim_controller AND TARGET gateway_service)
  add_test(NAME demo_quick_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/demo_quick_test.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
            ${CT_REFERENCE_PYTHON})
  set_tests_properties(demo_quick_test PROPERTIES LABELS "service;cli" TIMEOUT 600)
endif()
