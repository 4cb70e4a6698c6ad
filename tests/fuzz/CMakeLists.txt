# libFuzzer targets (issue 10), built only with -DCT_FUZZ=ON and clang: scripts/fuzz.sh
# configures build-fuzz/ and runs each for a given time on its corpus (corpus/<target>/).
# Every target runs under AddressSanitizer and UndefinedBehaviorSanitizer.
if(NOT CT_FUZZ)
  return()
endif()
function(ct_add_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()
ct_add_fuzzer(fuzz_image LIBS ct_image)
ct_add_fuzzer(fuzz_model_file LIBS ct_model)
ct_add_fuzzer(fuzz_csv LIBS ct_util)
ct_add_fuzzer(fuzz_vlm_reply LIBS ct_vlm)
if(TARGET ct_sim)
  ct_add_fuzzer(fuzz_episode_json LIBS ct_sim)
endif()
# Ingest's camera input (StreamFramesRequest) through the ingest engine.
if(TARGET ct_ingest_core)
  ct_add_fuzzer(fuzz_ingest_frames LIBS ct_ingest_core)
endif()
# The gateway's operator RPCs, in-process over the tests' fake peers.
if(TARGET ct_gateway_service)
  ct_add_fuzzer(fuzz_gateway_requests LIBS ct_gateway_service)
endif()
# The policy service's request handling, in-process on a small trained model.
if(TARGET ct_policy_service)
  ct_add_fuzzer(fuzz_policy_requests LIBS ct_policy_service ct_policy_core ct_pipeline)
endif()
# The store service's request handling, in-process on an in-memory store.
if(TARGET ct_store_service)
  ct_add_fuzzer(fuzz_store_requests LIBS ct_store_service ct_store)
endif()
# The concept service's request handling, in-process with the classic encoder and a toy model.
if(TARGET ct_concept_service)
  ct_add_fuzzer(fuzz_concept_requests LIBS ct_concept_service ct_concept_core ct_pipeline)
endif()
# The trainer service's request handling, in-process over an in-memory store.
if(TARGET ct_trainer_service)
  ct_add_fuzzer(fuzz_trainer_requests LIBS ct_trainer_service ct_trainer_core)
endif()
