# ct_concept_core: the encoder and concept layer of the active model (no gRPC);
# ct_concept_service: its gRPC handlers.
add_library(ct_concept_core concept_core.cc)
target_link_libraries(ct_concept_core PUBLIC ct_pipeline ct_service_base)
add_library(ct_concept_service concept_service.cc)
target_link_libraries(ct_concept_service PUBLIC ct_concept_core ct_service_common ct_grpc)
add_executable(concept_service main.cc)
target_link_libraries(concept_service PRIVATE ct_concept_service)
