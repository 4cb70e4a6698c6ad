# The services' shared parts, in three layers:
#   ct_service_catalog  the table of services, ports and peers: plain data (service_catalog.h)
#   ct_service_base     headers the service cores use: log fields, timestamps, ModelSource;
#                       protobuf messages only, no gRPC
#   ct_service_common   the gRPC bootstrap: ServiceMain, ServiceHost (health, reflection, limits,
#                       keepalive, logging, shutdown), TLS and roles, UnaryCall
add_library(ct_service_catalog service_catalog.cc)
target_link_libraries(ct_service_catalog PUBLIC ct_source_tree)
add_library(ct_service_base INTERFACE)
target_link_libraries(ct_service_base INTERFACE ct_proto nlohmann_json::nlohmann_json absl::status absl::statusor)
add_library(ct_service_common server.cc config.cc service_main.cc access_policy.cc security.cc security_flags.cc
  active_model_refresh.cc request_limits.cc)
target_link_libraries(ct_service_common PUBLIC ct_service_catalog ct_service_base ct_grpc ct_util gRPC::grpc++
  gRPC::grpc++_reflection nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings absl::str_format
  absl::flags absl::flags_parse absl::flags_usage)
