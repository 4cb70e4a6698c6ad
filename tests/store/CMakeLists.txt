if(NOT TARGET ct_store)
  return()
endif()
ct_add_test(NAME store_test
  SOURCES database_test.cc schema_test.cc store_test.cc concept_sets_test.cc episodes_test.cc
    labels_features_test.cc label_answers_test.cc models_test.cc decisions_test.cc commands_test.cc episode_import_test.cc capacity_test.cc
  LIBS ct_store ct_model ct_tree ct_sim ct_sim_proto ct_image ct_util nlohmann_json::nlohmann_json
  LABELS "unit")
if(TARGET ct_store_service)
  ct_add_test(NAME store_service_test
    SOURCES store_service_test.cc
    LIBS ct_store_service ct_store ct_model ct_tree ct_sim ct_sim_proto ct_image ct_util
    LABELS "service")
endif()
