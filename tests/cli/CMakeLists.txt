add_test(NAME ctree_cli_tree_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ctree_cli_test.sh $<TARGET_FILE:ctree> ${CMAKE_BINARY_DIR}/testdata/sklearn_tree)
set_tests_properties(ctree_cli_tree_test PROPERTIES FIXTURES_REQUIRED sklearn_tree LABELS "cli;reference"
  ENVIRONMENT "CT_PYTHON=${CT_REFERENCE_PYTHON}")
# ctree and `ctree stack up` on mutual TLS (certificates from scripts/make_certs.sh).
add_test(NAME ctree_cli_tls_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ctree_tls_test.sh $<TARGET_FILE:ctree> ${CMAKE_SOURCE_DIR})
set_tests_properties(ctree_cli_tls_test PROPERTIES LABELS "cli;service" TIMEOUT 120)
# docs/API.md is what the protos and the role table say (scripts/api_doc.py --write redoes it).
add_test(NAME api_doc_test COMMAND ${CT_REFERENCE_PYTHON} ${CMAKE_SOURCE_DIR}/scripts/api_doc.py --check)
set_tests_properties(api_doc_test PROPERTIES LABELS "unit")
