# ctree: each <group>_commands.cc registers its command group (see command.h).
file(GLOB CT_CTREE_COMMAND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_commands.cc)
add_executable(ctree main.cc args.cc client.cc bench_decide.cc ${CT_CTREE_COMMAND_SOURCES})
# ct_controller_client (bench decide's robots) is defined later, under services/.
target_link_libraries(ctree PRIVATE ct_controller_client ct_model ct_tree ct_util ct_service_common ct_grpc
  absl::strings absl::str_format nlohmann_json::nlohmann_json)
foreach(lib ct_recording ct_concept_set ct_vlm ct_sim ct_sim_proto ct_experiment ct_image ct_encoder ct_concept ct_linear ct_metrics ct_pipeline)
  if(TARGET ${lib})
    target_link_libraries(ctree PRIVATE ${lib})
  endif()
endforeach()
