# ct_labeler_core: labelling jobs (windows -> VLM -> stored answers; no gRPC);
# ct_labeler_service: handlers and the store backend over gRPC.
add_library(ct_labeler_core labeler_core.cc)
target_link_libraries(ct_labeler_core PUBLIC ct_vlm ct_proto ct_util PRIVATE absl::strings)
add_library(ct_labeler_service labeler_service.cc)
target_link_libraries(ct_labeler_service PUBLIC ct_labeler_core ct_service_common ct_grpc)
add_executable(labeler_service main.cc)
target_link_libraries(labeler_service PRIVATE ct_labeler_service)
