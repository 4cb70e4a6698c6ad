# Store service: thin gRPC handlers over common/store (ct_store).
if(NOT TARGET ct_store)
  return()
endif()
add_library(ct_store_service store_service.cc)
target_link_libraries(ct_store_service PUBLIC ct_store ct_service_common ct_grpc)
add_executable(store_service main.cc)
target_link_libraries(store_service PRIVATE ct_store_service absl::flags absl::flags_parse)
