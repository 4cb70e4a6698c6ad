# Service tests: real service binaries as subprocesses on free loopback ports.
add_library(ct_test_stack local_stack.cc)
target_link_libraries(ct_test_stack PUBLIC ct_service_common ct_grpc ct_util)
ct_add_test(NAME service_config_test SOURCES config_test.cc LIBS ct_service_common LABELS "unit")
if(TARGET ct_sim)
  ct_add_test(NAME stack_integration_test SOURCES stack_integration_test.cc
    LIBS ct_test_stack ct_sim ct_image ct_grpc LABELS "service")
endif()
