# sklearn parity: a fixture generates the reference cases with /usr/bin/python3.
add_test(NAME tree_sklearn_reference
  COMMAND ${CT_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/sklearn_reference.py
          --out ${CMAKE_BINARY_DIR}/testdata/sklearn_tree)
set_tests_properties(tree_sklearn_reference PROPERTIES FIXTURES_SETUP sklearn_tree LABELS "reference")

ct_add_test(NAME tree_sklearn_parity_test SOURCES sklearn_parity_test.cc
  LIBS ct_tree LABELS "reference" FIXTURES sklearn_tree)
ct_add_test(NAME tree_unit_test SOURCES tree_unit_test.cc LIBS ct_tree LABELS "unit")
ct_add_test(NAME tree_diagnosis_test SOURCES diagnosis_test.cc counterfactual_test.cc LIBS ct_tree LABELS "unit")
