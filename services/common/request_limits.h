// Per-RPC request size limits. gRPC C++ has one receive limit per server (ServerOptions::
// max_message_bytes, 64 MiB: what the largest RPC needs); every handler also checks its own
// request against the limit for its request type, so a 60 MiB ListTasksRequest is refused
// with a precise status instead of being handled. Every RPC has its own request message
// (proto_shape_test), so the type names the RPC.
//
//   grpc::Status Impl::PutDecision(grpc::ServerContext*, const v1::PutDecisionRequest* req, ...) {
//     if (grpc::Status s = CheckRequestSize(*req); !s.ok()) return s;   // RESOURCE_EXHAUSTED
//
// Thread-safety: pure.
#pragma once

#include <google/protobuf/message.h>
#include <grpcpp/grpcpp.h>

#include <cstddef>
#include <map>
#include <string>

namespace concepttree::services {

// The limit for a request type (full protobuf name, e.g. "concepttree.v1.PutFrameRequest"):
// 64 MiB for bulk transfers (models, feature batches, batched inference), 16 MiB for requests
// that carry one frame or one window's labels, 1 MiB for everything else.
size_t RequestSizeLimit(const std::string& request_type);
// The request types with a larger limit than the default, and their limits.
const std::map<std::string, size_t>& LargerRequestSizeLimits();
inline constexpr size_t kDefaultRequestSizeLimit = 1 << 20;

// OK, or RESOURCE_EXHAUSTED naming the request type, its size and its limit.
grpc::Status CheckRequestSize(const google::protobuf::Message& request);

}  // namespace concepttree::services
