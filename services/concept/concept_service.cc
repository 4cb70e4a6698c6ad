#include "services/concept/concept_service.h"

#include "absl/strings/str_cat.h"
#include "services/common/request_limits.h"
#include "services/common/rpc.h"

namespace concepttree::services {
namespace {

void FillLoaded(const ConceptModel& m, v1::LoadedModel* out) {
  out->set_model_version(m.version);
  out->set_encoder_id(m.encoder->id());
  out->set_encoder_version(m.encoder->version());
  for (const auto& n : m.policy.concept_names()) out->add_concepts(n);
}

}  // namespace

absl::StatusOr<v1::Frame> ConceptServiceImpl::Resolve(const v1::Frame& f) {
  if (!f.image().empty()) return f;
  if (f.frame_id() <= 0) return absl::InvalidArgumentError("frame has neither image bytes nor a stored frame_id");
  v1::GetFrameRequest req;
  req.set_frame_id(f.frame_id());
  auto r = Call("store.GetFrame", deadline_ms_, *store_, &v1::StoreService::StubInterface::GetFrame, req);
  if (!r.ok()) return r.status();
  return r->frame();
}

grpc::Status ConceptServiceImpl::Infer(grpc::ServerContext*, const v1::InferRequest* req, v1::InferResponse* resp) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->task().empty()) return ToGrpcStatus(absl::InvalidArgumentError("task is required"));
  auto frame = Resolve(req->frame());
  if (!frame.ok()) return ToGrpcStatus(frame.status());
  auto r = engine_->Infer(*frame, req->task(), req->model_version());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *resp->mutable_concepts() = std::move(r->concepts);
  resp->set_model_version(r->model_version);
  *resp->mutable_timings() = r->timings;
  return grpc::Status::OK;
}

grpc::Status ConceptServiceImpl::InferBatch(grpc::ServerContext* ctx, const v1::InferBatchRequest* req,
                                            v1::InferBatchResponse* resp) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->task().empty()) return ToGrpcStatus(absl::InvalidArgumentError("task is required"));
  // Pin one model for the whole batch so every vector comes from the same version.
  auto model = engine_->Model(req->task(), req->model_version());
  if (!model.ok()) return ToGrpcStatus(model.status());
  for (int i = 0; i < req->frames_size(); ++i) {
    if (ctx->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "client canceled the batch");
    auto frame = Resolve(req->frames(i));
    if (!frame.ok()) return ToGrpcStatus(absl::Status(frame.status().code(), absl::StrCat("frame ", i, ": ", frame.status().message())));
    auto r = engine_->Infer(*frame, req->task(), (*model)->version);
    if (!r.ok()) return ToGrpcStatus(absl::Status(r.status().code(), absl::StrCat("frame ", i, ": ", r.status().message())));
    *resp->add_concepts() = std::move(r->concepts);
  }
  resp->set_model_version((*model)->version);
  return grpc::Status::OK;
}

grpc::Status ConceptServiceImpl::GetLoadedModel(grpc::ServerContext*, const v1::GetLoadedModelRequest* req,
                                                v1::GetLoadedModelResponse* resp) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto m = engine_->Model(req->task(), "");
  if (!m.ok()) return ToGrpcStatus(m.status());
  FillLoaded(**m, resp->mutable_model());
  return grpc::Status::OK;
}

grpc::Status ConceptServiceImpl::ReloadModel(grpc::ServerContext*, const v1::ReloadModelRequest* req,
                                             v1::ReloadModelResponse* resp) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto m = engine_->Reload(req->task());
  if (!m.ok()) return ToGrpcStatus(m.status());
  FillLoaded(**m, resp->mutable_model());
  return grpc::Status::OK;
}

}  // namespace concepttree::services
