# Service tests: real service binaries as subprocesses on free loopback ports.
# ct_test_runs_services(test): the test starts the six service binaries, so they build first.
function(ct_test_runs_services test)
  if(NOT TARGET ${test})
    return()
  endif()
  foreach(bin store_service concept_service policy_service ingest_service trainer_service gateway_service
              labeler_service)
    if(TARGET ${bin})
      add_dependencies(${test} ${bin})
    endif()
  endforeach()
endfunction()
add_library(ct_test_stack local_stack.cc)
target_link_libraries(ct_test_stack PUBLIC ct_service_common ct_grpc ct_util)
ct_add_test(NAME service_config_test SOURCES config_test.cc LIBS ct_service_common LABELS "unit")
# Every RPC has its own request and response message (the API's shape rule).
ct_add_test(NAME proto_shape_test SOURCES proto_shape_test.cc LIBS ct_grpc LABELS "unit")
if(TARGET ct_sim)
  ct_add_test(NAME stack_integration_test SOURCES stack_integration_test.cc
    LIBS ct_test_stack ct_sim ct_sim_proto ct_image ct_pipeline ct_grpc LABELS "service")
endif()
ct_add_test(NAME labeler_test SOURCES labeler_test.cc
  LIBS ct_test_stack ct_grpc ct_util PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json absl::strings LABELS "service")
if(TARGET labeler_test AND TARGET labeler_service AND TARGET store_service)
  add_dependencies(labeler_test labeler_service store_service)
endif()
if(TARGET ct_sim)
  ct_add_test(NAME recording_import_test SOURCES recording_import_test.cc
    LIBS ct_test_stack ct_sim ct_image ct_grpc ct_util PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json absl::strings
      opencv_videoio opencv_imgproc LABELS "service")
  ct_test_runs_services(recording_import_test)
  if(TARGET recording_import_test AND TARGET labeler_service AND TARGET ctree)
    add_dependencies(recording_import_test labeler_service ctree)
  endif()
endif()
ct_add_test(NAME concepts_cli_test SOURCES concepts_cli_test.cc
  LIBS ct_test_stack PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json absl::strings LABELS "service")
if(TARGET concepts_cli_test AND TARGET store_service AND TARGET ctree)
  add_dependencies(concepts_cli_test store_service ctree)
endif()
ct_add_test(NAME gateway_restart_test SOURCES gateway_restart_test.cc LIBS ct_test_stack ct_grpc LABELS "service")
if(TARGET gateway_restart_test AND TARGET gateway_service AND TARGET store_service)
  add_dependencies(gateway_restart_test gateway_service store_service)
endif()
# Health, reflection and SIGTERM of every service binary, from a client that does not link
# gRPC's reflection library (see the test's header).
ct_add_test(NAME service_reflection_test SOURCES reflection_test.cc
  LIBS ct_reflection_client ct_grpc ct_service_catalog LABELS "service")
ct_test_runs_services(service_reflection_test)
# Mutual TLS and the per-RPC role check; certificates from scripts/make_certs.sh (openssl).
if(TARGET ct_store_service)
  ct_add_test(NAME auth_test SOURCES auth_test.cc LIBS ct_store_service ct_test_stack ct_grpc LABELS "service")
  if(TARGET auth_test AND TARGET store_service)
    add_dependencies(auth_test store_service)
  endif()
endif()
# The bad-input corpus: hostile requests built by reflection for every RPC of the six services.
ct_add_test(NAME bad_input_test SOURCES bad_input_test.cc LIBS ct_test_stack ct_grpc LABELS "service")
ct_test_runs_services(bad_input_test)
# Two policy replicas on one store: an activation through one reaches the other (--model_refresh_ms).
ct_add_test(NAME policy_replicas_test SOURCES policy_replicas_test.cc LIBS ct_test_stack ct_pipeline ct_grpc LABELS "service")
if(TARGET policy_replicas_test AND TARGET policy_service AND TARGET store_service)
  add_dependencies(policy_replicas_test policy_service store_service)
endif()
# Certificate files replaced on disk are served without a restart; revoked certificates are refused.
ct_add_test(NAME tls_rotation_test SOURCES tls_rotation_test.cc LIBS ct_test_stack ct_grpc LABELS "service")
if(TARGET tls_rotation_test AND TARGET store_service)
  add_dependencies(tls_rotation_test store_service)
endif()
# Per-RPC request size limits, in the table and at a real store.
ct_add_test(NAME request_limits_test SOURCES request_limits_test.cc LIBS ct_test_stack ct_grpc LABELS "service")
if(TARGET request_limits_test AND TARGET store_service)
  add_dependencies(request_limits_test store_service)
endif()
