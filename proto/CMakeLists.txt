# Model-file protos (protobuf only, no gRPC): the method library may depend on these.
add_library(ct_model_proto concepttree/v1/model.proto)
target_link_libraries(ct_model_proto PUBLIC ct_source_tree protobuf::libprotobuf)
protobuf_generate(TARGET ct_model_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})

# Messages of the RPC surface (protobuf only): usable by common/ code such as the store.
set(CT_RPC_PROTOS
  concepttree/v1/common.proto concepttree/v1/records.proto concepttree/v1/store.proto concepttree/v1/ingest.proto
  concepttree/v1/concept.proto concepttree/v1/policy.proto concepttree/v1/trainer.proto
  concepttree/v1/config.proto concepttree/v1/gateway.proto concepttree/v1/labeler.proto
  grpc/health/v1/health.proto)
add_library(ct_proto ${CT_RPC_PROTOS})
target_link_libraries(ct_proto PUBLIC ct_model_proto protobuf::libprotobuf)
protobuf_generate(TARGET ct_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})

# gRPC stubs, built once as one library that every service and client links.
find_program(CT_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
add_library(ct_grpc ${CT_RPC_PROTOS})
target_link_libraries(ct_grpc PUBLIC ct_proto gRPC::grpc++)
protobuf_generate(TARGET ct_grpc LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=${CT_GRPC_CPP_PLUGIN}"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})

# The server reflection protocol for test clients only: gRPC's reflection library (which every
# service links) defines the same messages, so the two never meet in one binary.
add_library(ct_reflection_client grpc/reflection/v1alpha/reflection.proto)
target_link_libraries(ct_reflection_client PUBLIC ct_source_tree protobuf::libprotobuf gRPC::grpc++)
protobuf_generate(TARGET ct_reflection_client LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})
protobuf_generate(TARGET ct_reflection_client LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=${CT_GRPC_CPP_PLUGIN}"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR})
