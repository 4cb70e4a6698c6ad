# ct_ingest_core: the bounded frame queue and preprocessing (no gRPC); ct_ingest_service: handlers.
add_library(ct_ingest_core ingest_core.cc)
target_link_libraries(ct_ingest_core PUBLIC ct_pipeline ct_image ct_service_base)
add_library(ct_ingest_service ingest_service.cc)
target_link_libraries(ct_ingest_service PUBLIC ct_ingest_core ct_service_common ct_grpc)
add_executable(ingest_service main.cc)
target_link_libraries(ingest_service PRIVATE ct_ingest_service absl::flags)
