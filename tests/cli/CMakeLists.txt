add_test(NAME ctree_cli_tree_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ctree_cli_test.sh $<TARGET_FILE:ctree> ${CMAKE_BINARY_DIR}/testdata/sklearn_tree)
set_tests_properties(ctree_cli_tree_test PROPERTIES FIXTURES_REQUIRED sklearn_tree LABELS "cli;reference"
  ENVIRONMENT "CT_PYTHON=${CT_REFERENCE_PYTHON}")
