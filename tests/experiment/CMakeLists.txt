ct_add_test(NAME experiment_test SOURCES experiment_test.cc
  LIBS ct_experiment ct_pipeline ct_model ct_util nlohmann_json::nlohmann_json LABELS "unit")
# `ctree experiment --quick` end to end (about a minute on 2 cores; see docs/RESULTS.md).
if(TARGET ctree)
  add_test(NAME experiment_cli_quick_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/experiment_cli_test.sh $<TARGET_FILE:ctree> ${CT_REFERENCE_PYTHON})
  set_tests_properties(experiment_cli_quick_test PROPERTIES LABELS "experiment;cli" TIMEOUT 400)
endif()
ct_add_test(NAME feature_cache_test SOURCES feature_cache_test.cc LIBS ct_experiment LABELS "unit")
ct_add_test(NAME experiment_vlm_policy_test SOURCES vlm_policy_test.cc
  LIBS ct_experiment ct_image ct_util PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json absl::strings LABELS "unit")
ct_add_test(NAME experiment_gating_test SOURCES gating_test.cc LIBS ct_experiment LABELS "unit")
