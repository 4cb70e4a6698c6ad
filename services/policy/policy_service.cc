#include "services/policy/policy_service.h"

#include "common/util/status_macros.h"
#include "services/common/request_limits.h"
#include "services/common/rpc.h"

namespace concepttree::services {

PolicyBackend MakeGrpcPolicyBackend(ModelSource* models, std::shared_ptr<v1::StoreService::StubInterface> store,
                                    std::shared_ptr<v1::ConceptService::StubInterface> concept_stub, int deadline_ms) {
  PolicyBackend b;
  b.models = models;
  b.infer = [concept_stub, deadline_ms](const v1::Frame& f, const std::string& task,
                                        const std::string& version) -> absl::StatusOr<v1::InferResponse> {
    v1::InferRequest req;
    *req.mutable_frame() = f;
    req.set_task(task);
    req.set_model_version(version);
    return Call("concept.Infer", deadline_ms, *concept_stub, &v1::ConceptService::StubInterface::Infer, req);
  };
  b.put_decision = [store, deadline_ms](const v1::Decision& d) -> absl::Status {
    v1::PutDecisionRequest req;
    *req.mutable_decision() = d;
    return Call("store.PutDecision", deadline_ms, *store, &v1::StoreService::StubInterface::PutDecision, req).status();
  };
  b.get_decision = [store, deadline_ms](const std::string& id) -> absl::StatusOr<v1::Decision> {
    v1::GetDecisionRequest req;
    req.set_decision_id(id);
    ASSIGN_OR_RETURN(auto r, Call("store.GetDecision", deadline_ms, *store, &v1::StoreService::StubInterface::GetDecision, req));
    return r.decision();
  };
  b.put_intervention = [store, deadline_ms](const v1::Intervention& iv) -> absl::Status {
    v1::PutInterventionRequest req;
    *req.mutable_intervention() = iv;
    return Call("store.PutIntervention", deadline_ms, *store, &v1::StoreService::StubInterface::PutIntervention, req)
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

grpc::Status PolicyServiceImpl::Predict(grpc::ServerContext*, const v1::PredictRequest* req, v1::PredictResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Predict(*req, out->mutable_timings()), out->mutable_decision());
}
grpc::Status PolicyServiceImpl::Explain(grpc::ServerContext*, const v1::ExplainRequest* req, v1::ExplainResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Explain(req->decision_id()), out->mutable_decision());
}
grpc::Status PolicyServiceImpl::Intervene(grpc::ServerContext*, const v1::InterveneRequest* req,
                                          v1::InterveneResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Intervene(*req), out->mutable_intervention());
}
grpc::Status PolicyServiceImpl::Diagnose(grpc::ServerContext*, const v1::DiagnoseRequest* req, v1::DiagnoseResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Diagnose(*req), out);
}
grpc::Status PolicyServiceImpl::Counterfactual(grpc::ServerContext*, const v1::CounterfactualRequest* req,
                                               v1::CounterfactualResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Counterfactual(*req), out);
}
grpc::Status PolicyServiceImpl::Export(grpc::ServerContext*, const v1::ExportRequest* req, v1::ExportResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(engine_->Export(*req), out);
}
grpc::Status PolicyServiceImpl::ResetEpisode(grpc::ServerContext*, const v1::ResetEpisodeRequest* req,
                                             v1::ResetEpisodeResponse*) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->episode_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("episode_id is required"));
  engine_->ResetEpisode(req->episode_id());
  return grpc::Status::OK;
}
grpc::Status PolicyServiceImpl::ReloadTree(grpc::ServerContext*, const v1::ReloadTreeRequest* req,
                                            v1::ReloadTreeResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto m = engine_->Reload(req->task());
  if (!m.ok()) return ToGrpcStatus(m.status());
  out->set_model_version((*m)->version);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
