# ct_trainer_core: training jobs (load, encode, assemble, train, score, register; no gRPC);
# ct_trainer_service: handlers and the gRPC backend.
add_library(ct_trainer_core trainer_core.cc)
target_link_libraries(ct_trainer_core PUBLIC ct_pipeline ct_metrics ct_service_base)
add_library(ct_trainer_service trainer_service.cc)
target_link_libraries(ct_trainer_service PUBLIC ct_trainer_core ct_service_common ct_grpc)
add_executable(trainer_service main.cc)
target_link_libraries(trainer_service PRIVATE ct_trainer_service)
