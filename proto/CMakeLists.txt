# Model-file protos (protobuf only, no gRPC): the method library may depend on these.
add_library(ct_model_proto concepttree/v1/model.proto)
target_link_libraries(ct_model_proto PUBLIC protobuf::libprotobuf)
protobuf_generate(TARGET ct_model_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})
target_include_directories(ct_model_proto PUBLIC ${CMAKE_BINARY_DIR})
