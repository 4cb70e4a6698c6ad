# The simulated Panda controller: the kitchen of ct_sim driven as a robot (sim_cell, no
# gRPC), the controller side of the gateway protocol (controller_client, reusable by a real
# bridge), and the camera stream to the ingest service.
add_library(ct_sim_cell sim_cell.cc sim_frames.cc)
target_link_libraries(ct_sim_cell PUBLIC ct_sim ct_image ct_proto absl::status absl::statusor absl::strings
  absl::str_format opencv_core)
add_library(ct_controller_client controller_client.cc camera_streamer.cc bench_robot.cc sim_labeler.cc sim_vlm_endpoint.cc)
target_link_libraries(ct_controller_client PUBLIC ct_sim_cell ct_service_common ct_grpc nlohmann_json::nlohmann_json
  PRIVATE ct_util PkgConfig::CPPHTTPLIB)
add_executable(sim_controller main.cc)
target_link_libraries(sim_controller PRIVATE ct_controller_client absl::flags absl::flags_parse)
