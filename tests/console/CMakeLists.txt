# The operator console in headless chromium (Debian's chromium + chromium-driver).
if(TARGET ct_sim_cell)
  ct_add_test(NAME console_browser_test SOURCES console_browser_test.cc webdriver.cc
    LIBS ct_test_stack ct_store ct_sim_cell ct_pipeline ct_encoder ct_grpc ct_service_common PkgConfig::CPPHTTPLIB
      nlohmann_json::nlohmann_json absl::strings LABELS "service;browser")
  if(TARGET console_browser_test)
    foreach(bin console_service gateway_service sim_controller store_service ingest_service concept_service
                policy_service labeler_service ctree)
      if(TARGET ${bin})
        add_dependencies(console_browser_test ${bin})
      endif()
    endforeach()
  endif()
endif()
