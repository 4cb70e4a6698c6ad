#include "services/policy/policy_service.h"

#include "services/common/rpc.h"

namespace concepttree::services {

PolicyBackend MakeGrpcPolicyBackend(ModelSource* models, std::shared_ptr<v1::StoreService::StubInterface> store,
                                    std::shared_ptr<v1::ConceptService::StubInterface> concept_stub, int deadline_ms) {
  PolicyBackend b;
  b.models = models;
  b.infer = [concept_stub, deadline_ms](const v1::Frame& f, const std::string& task,
                                        const std::string& version) -> absl::StatusOr<v1::ConceptVector> {
    v1::InferRequest req;
    *req.mutable_frame() = f;
    req.set_task(task);
    req.set_model_version(version);
    auto r = UnaryCall<v1::InferResponse>(
        "concept.Infer", deadline_ms,
        [&](grpc::ClientContext* c, v1::InferResponse* out) { return concept_stub->Infer(c, req, out); });
    if (!r.ok()) return r.status();
    return r->concepts();
  };
  b.put_decision = [store, deadline_ms](const v1::Decision& d) -> absl::Status {
    return UnaryCall<v1::Decision>("store.PutDecision", deadline_ms,
                                   [&](grpc::ClientContext* c, v1::Decision* out) { return store->PutDecision(c, d, out); })
        .status();
  };
  b.get_decision = [store, deadline_ms](const std::string& id) -> absl::StatusOr<v1::Decision> {
    v1::GetDecisionRequest req;
    req.set_decision_id(id);
    return UnaryCall<v1::Decision>(
        "store.GetDecision", deadline_ms,
        [&](grpc::ClientContext* c, v1::Decision* out) { return store->GetDecision(c, req, out); });
  };
  b.put_intervention = [store, deadline_ms](const v1::Intervention& iv) -> absl::Status {
    return UnaryCall<v1::Intervention>(
               "store.PutIntervention", deadline_ms,
               [&](grpc::ClientContext* c, v1::Intervention* out) { return store->PutIntervention(c, iv, out); })
        .status();
  };
  return b;
}

template <typename T, typename U>
static grpc::Status Reply(absl::StatusOr<T> r, U* out) {
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status PolicyServiceImpl::Predict(grpc::ServerContext*, const v1::PredictRequest* req, v1::Decision* out) {
  return Reply(engine_->Predict(*req), out);
}
grpc::Status PolicyServiceImpl::Explain(grpc::ServerContext*, const v1::ExplainRequest* req, v1::Decision* out) {
  return Reply(engine_->Explain(req->decision_id()), out);
}
grpc::Status PolicyServiceImpl::Intervene(grpc::ServerContext*, const v1::InterveneRequest* req,
                                          v1::Intervention* out) {
  return Reply(engine_->Intervene(*req), out);
}
grpc::Status PolicyServiceImpl::Diagnose(grpc::ServerContext*, const v1::DiagnoseRequest* req, v1::Diagnosis* out) {
  return Reply(engine_->Diagnose(*req), out);
}
grpc::Status PolicyServiceImpl::Export(grpc::ServerContext*, const v1::ExportRequest* req, v1::ExportResponse* out) {
  return Reply(engine_->Export(*req), out);
}
grpc::Status PolicyServiceImpl::ResetEpisode(grpc::ServerContext*, const v1::ResetEpisodeRequest* req,
                                             v1::ResetEpisodeResponse*) {
  if (req->episode_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("episode_id is required"));
  engine_->ResetEpisode(req->episode_id());
  return grpc::Status::OK;
}
grpc::Status PolicyServiceImpl::ReloadModel(grpc::ServerContext*, const v1::PolicyReloadRequest* req,
                                            v1::PolicyReloadResponse* out) {
  auto m = engine_->Reload(req->task());
  if (!m.ok()) return ToGrpcStatus(m.status());
  out->set_model_version((*m)->version);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
