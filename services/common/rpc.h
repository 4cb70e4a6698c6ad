// Calling another service: one deadline per call, errors as absl::Status naming the call.
//
//   auto stub = v1::StoreService::NewStub(MakeChannel(addr));
//   v1::GetDecisionRequest req;
//   req.set_decision_id(id);
//   ASSIGN_OR_RETURN(v1::GetDecisionResponse r,
//                    Call("store.GetDecision", 5000, *stub, &v1::StoreService::StubInterface::GetDecision, req));
//
// Thread-safety: stubs are thread-safe; these helpers are stateless.
#pragma once

#include <functional>
#include <string>
#include <type_traits>

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/sync_stream.h>

#include "absl/status/statusor.h"
#include "services/common/server.h"

namespace concepttree::services {

// One unary call of `method` on `stub` with a deadline of `deadline_ms`; a failure names
// the call (`what`, e.g. "store.GetDecision"). The request type comes from the method, so a
// wrong request is a compile error that names it.
template <typename Stub, typename StubBase, typename Req, typename Resp>
absl::StatusOr<Resp> Call(const std::string& what, int deadline_ms, Stub& stub,
                          grpc::Status (StubBase::*method)(grpc::ClientContext*, const Req&, Resp*),
                          const std::type_identity_t<Req>& request) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx, deadline_ms);
  Resp out;
  const grpc::Status s = (stub.*method)(&ctx, request, &out);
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
