# The robot gateway: the core against fakes (unit), the gRPC surface with fake
# controllers (service), and the closed loop with every service and the simulated
# controller as processes (service).
ct_add_test(NAME gateway_core_test SOURCES gateway_core_test.cc gateway_safety_test.cc LIBS ct_gateway_core LABELS "unit")
ct_add_test(NAME gateway_service_test SOURCES gateway_service_test.cc
  LIBS ct_gateway_service ct_controller_client LABELS "service")
ct_add_test(NAME sim_cell_test SOURCES sim_cell_test.cc LIBS ct_sim_cell LABELS "unit")
if(TARGET ct_store AND TARGET ct_sim)
  ct_add_test(NAME gateway_closed_loop_test SOURCES gateway_closed_loop_test.cc
    LIBS ct_test_stack ct_store ct_sim_cell ct_pipeline ct_encoder ct_grpc ct_service_common
      nlohmann_json::nlohmann_json LABELS "service")
  # The same fixture with mutual TLS and the role checks (certificates from scripts/make_certs.sh).
  ct_add_test(NAME gateway_tls_test SOURCES gateway_tls_test.cc
    LIBS ct_test_stack ct_store ct_sim_cell ct_pipeline ct_encoder ct_grpc ct_service_common LABELS "service")
  # kill -9 of every service in turn during closed-loop episodes (CT_KILL_HARNESS_KILLS, default 12).
  ct_add_test(NAME kill_harness_test SOURCES kill_harness_test.cc COST 55
    LIBS ct_test_stack ct_store ct_sim_cell ct_pipeline ct_encoder ct_grpc ct_service_common LABELS "service;fault")
  # N robots at a camera rate for a fixed time (CT_LOAD_ROBOTS, CT_LOAD_SECONDS, CT_LOAD_FPS).
  ct_add_test(NAME load_test SOURCES load_test.cc COST 80
    LIBS ct_test_stack ct_store ct_sim_cell ct_pipeline ct_encoder ct_grpc ct_service_common LABELS "service;load")
  foreach(t gateway_closed_loop_test gateway_tls_test kill_harness_test load_test)
    if(TARGET ${t})
      # The tests run these binaries from ${CMAKE_BINARY_DIR}/bin.
      foreach(bin gateway_service sim_controller store_service ingest_service concept_service policy_service
                  labeler_service ctree)
        if(TARGET ${bin})
          add_dependencies(${t} ${bin})
        endif()
      endforeach()
    endif()
  endforeach()
endif()
ct_add_test(NAME gateway_rooms_test SOURCES gateway_rooms_test.cc LIBS ct_gateway_core LABELS "unit")
