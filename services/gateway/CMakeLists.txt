# The robot gateway: controller sessions, the command ledger, the e-stop latch, the event log
# and the episode runner (ct_gateway_core, no gRPC); ct_gateway_service: the gRPC handlers,
# the controller stream and the peers' stubs.
add_library(ct_gateway_core
  gateway_options.cc session_table.cc command_ledger.cc estop_latch.cc event_log.cc gateway_state.cc
  skill_chooser.cc episode_runner.cc episode_start.cc gateway_core.cc)
target_link_libraries(ct_gateway_core PUBLIC ct_service_base ct_util nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings)
add_library(ct_gateway_service gateway_service.cc)
target_link_libraries(ct_gateway_service PUBLIC ct_gateway_core ct_service_common ct_grpc)
add_executable(gateway_service main.cc)
target_link_libraries(gateway_service PRIVATE ct_gateway_service absl::flags)
