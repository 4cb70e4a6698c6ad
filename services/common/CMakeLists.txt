# Shared service bootstrap (gRPC): health, reflection, limits, keepalive, logging, shutdown.
# The table of services, ports and peers: plain data, no gRPC (service_catalog.h).
add_library(ct_service_catalog service_catalog.cc)
add_library(ct_service_common server.cc config.cc service_main.cc access_policy.cc security.cc security_flags.cc)
target_link_libraries(ct_service_common PUBLIC ct_service_catalog ct_grpc ct_util gRPC::grpc++ gRPC::grpc++_reflection nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::str_format absl::flags absl::flags_parse absl::flags_usage)
