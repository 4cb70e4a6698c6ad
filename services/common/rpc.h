// Calling another service: one deadline per call, errors as absl::Status naming the call.
//
//   auto stub = v1::StoreService::NewStub(MakeChannel(addr));
//   ASSIGN_OR_RETURN(v1::Decision d,
//       UnaryCall<v1::Decision>("store.GetDecision", 5000,
//           [&](grpc::ClientContext* c, v1::Decision* out) { return stub->GetDecision(c, req, out); }));
//
// Thread-safety: stubs are thread-safe; these helpers are stateless.
#pragma once

#include <functional>
#include <string>

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/sync_stream.h>

#include "absl/status/statusor.h"
#include "services/common/server.h"

namespace concepttree::services {

template <typename Resp>
absl::StatusOr<Resp> UnaryCall(const std::string& what, int deadline_ms,
                               const std::function<grpc::Status(grpc::ClientContext*, Resp*)>& fn) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx, deadline_ms);
  Resp out;
  const grpc::Status s = fn(&ctx, &out);
  if (!s.ok()) return FromGrpcStatus(s, what);
  return out;
}

// Reads a server stream to the end; `on_item` may stop early by returning false.
template <typename Item>
absl::Status ReadStream(const std::string& what, grpc::ClientContext* ctx, ::grpc::ClientReaderInterface<Item>* reader,
                        const std::function<bool(const Item&)>& on_item) {
  Item item;
  bool stopped = false;
  while (reader->Read(&item)) {
    if (!on_item(item)) {
      stopped = true;
      ctx->TryCancel();
      break;
    }
  }
  const grpc::Status s = reader->Finish();
  if (stopped) return absl::OkStatus();
  return FromGrpcStatus(s, what);
}

// Wall clock helpers for google.protobuf.Timestamp fields.
int64_t NowUnixNanos();

}  // namespace concepttree::services
