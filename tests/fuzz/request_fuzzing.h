// What the service-request fuzzers share: one RPC picked by the first input byte, its request
// parsed from the rest, and the rule that a request which parsed gets a precise status.
//
//   #define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)
//   const std::vector<fuzzing::Handler>& Handlers() { static const ... h = {CT_UNARY(Predict), ...}; return h; }
//   CT_FUZZ_REQUEST_ENTRY("fuzz_policy_requests", Handlers)
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <vector>

#include <google/protobuf/stubs/logging.h>
#include <grpcpp/grpcpp.h>

namespace concepttree::fuzzing {

// Parses the request; runs the handler when it parsed (`parsed` says so).
using Handler = std::function<grpc::Status(const uint8_t* data, size_t size, bool* parsed)>;

// A Handler for RPC `Method` of the service object `service` (its FooRequest / FooResponse).
#define CT_FUZZ_UNARY(service, Method)                                       \
  [](const uint8_t* data, size_t size, bool* parsed) {                       \
    ::concepttree::v1::Method##Request request;                              \
    *parsed = request.ParseFromArray(data, static_cast<int>(size));           \
    if (!*parsed) return grpc::Status::OK;                                    \
    ::concepttree::v1::Method##Response response;                            \
    grpc::ServerContext ctx;                                                 \
    return (service).Method(&ctx, &request, &response);                      \
  }

// protobuf logs every string field with invalid UTF-8 it parses; a fuzzer makes many.
inline void SilenceProtobufLogs() { google::protobuf::SetLogHandler(nullptr); }

// Runs the handler the first byte picks on the rest of the input. A handler that answers
// INTERNAL, UNKNOWN or DATA_LOSS to a request that parsed is a finding: abort.
inline int RunOne(const char* fuzzer, const std::vector<Handler>& handlers, const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int which = data[0] % static_cast<int>(handlers.size());
  bool parsed = false;
  const grpc::Status s = handlers[which](data + 1, size - 1, &parsed);
  if (parsed && (s.error_code() == grpc::StatusCode::INTERNAL || s.error_code() == grpc::StatusCode::UNKNOWN ||
                 s.error_code() == grpc::StatusCode::DATA_LOSS)) {
    std::fprintf(stderr, "%s: handler %d answered %d: %s\n", fuzzer, which, static_cast<int>(s.error_code()),
                 s.error_message().c_str());
    std::abort();
  }
  return 0;
}

}  // namespace concepttree::fuzzing

// libFuzzer's entry points for a request fuzzer named `fuzzer` over `handlers()`.
#define CT_FUZZ_REQUEST_ENTRY(fuzzer, handlers)                                      \
  extern "C" int LLVMFuzzerInitialize(int*, char***) {                               \
    ::concepttree::fuzzing::SilenceProtobufLogs();                                   \
    return 0;                                                                        \
  }                                                                                  \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {          \
    return ::concepttree::fuzzing::RunOne(fuzzer, handlers(), data, size);           \
  }
