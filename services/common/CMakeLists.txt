# Shared service bootstrap (gRPC): health, reflection, limits, keepalive, logging, shutdown.
add_library(ct_service_common server.cc config.cc access_policy.cc security.cc security_flags.cc)
target_link_libraries(ct_service_common PUBLIC ct_grpc ct_util gRPC::grpc++ gRPC::grpc++_reflection nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::str_format absl::flags absl::flags_parse)
