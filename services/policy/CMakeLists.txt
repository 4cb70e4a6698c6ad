# ct_policy_core: the tree policy, history and concept overrides (no gRPC); ct_policy_service:
# handlers and the gRPC backend.
add_library(ct_policy_core policy_core.cc)
target_link_libraries(ct_policy_core PUBLIC ct_pipeline ct_service_base)
add_library(ct_policy_service policy_service.cc)
target_link_libraries(ct_policy_service PUBLIC ct_policy_core ct_service_common ct_grpc)
add_executable(policy_service main.cc)
target_link_libraries(policy_service PRIVATE ct_policy_service)
