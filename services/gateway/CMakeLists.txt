# The robot gateway: controller sessions, the command table, episodes, e-stop.
add_library(ct_gateway_core
  gateway_options.cc session_table.cc command_ledger.cc estop_latch.cc event_log.cc gateway_state.cc
  skill_chooser.cc episode_runner.cc episode_start.cc gateway_core.cc gateway_service.cc)
target_link_libraries(ct_gateway_core PUBLIC ct_service_common ct_grpc ct_util nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings)
add_executable(gateway_service main.cc)
target_link_libraries(gateway_service PRIVATE ct_gateway_core absl::flags absl::flags_parse)
