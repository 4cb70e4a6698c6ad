ct_add_test(NAME sparse_linear_test
  SOURCES sparse_linear_test.cc
  LIBS ct_linear
  LABELS linear unit)
# Needs /usr/bin/python3 with python3-sklearn (env CT_PYTHON); fails, never skips.
ct_add_test(NAME linear_sklearn_compare_test
  SOURCES sklearn_compare_test.cc
  LIBS ct_linear nlohmann_json::nlohmann_json
  LABELS linear reference)
if(TARGET linear_sklearn_compare_test)
  target_compile_definitions(linear_sklearn_compare_test PRIVATE
    CT_TEST_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endif()
