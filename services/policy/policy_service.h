// gRPC handlers of concepttree.v1.PolicyService over PolicyEngine, and the backend that
// reaches the store and the concept service. Thread-safety: thread-safe.
#pragma once

#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/policy/policy_core.h"

namespace concepttree::services {

PolicyBackend MakeGrpcPolicyBackend(ModelSource* models, std::shared_ptr<v1::StoreService::StubInterface> store,
                                    std::shared_ptr<v1::ConceptService::StubInterface> concept_stub, int deadline_ms);

class PolicyServiceImpl final : public v1::PolicyService::Service {
 public:
  explicit PolicyServiceImpl(PolicyEngine* engine) : engine_(engine) {}
  grpc::Status Predict(grpc::ServerContext*, const v1::PredictRequest*, v1::PredictResponse*) override;
  grpc::Status Explain(grpc::ServerContext*, const v1::ExplainRequest*, v1::ExplainResponse*) override;
  grpc::Status Intervene(grpc::ServerContext*, const v1::InterveneRequest*, v1::InterveneResponse*) override;
  grpc::Status Diagnose(grpc::ServerContext*, const v1::DiagnoseRequest*, v1::DiagnoseResponse*) override;
  grpc::Status Counterfactual(grpc::ServerContext*, const v1::CounterfactualRequest*,
                              v1::CounterfactualResponse*) override;
  grpc::Status Export(grpc::ServerContext*, const v1::ExportRequest*, v1::ExportResponse*) override;
  grpc::Status ResetEpisode(grpc::ServerContext*, const v1::ResetEpisodeRequest*, v1::ResetEpisodeResponse*) override;
  grpc::Status ReloadTree(grpc::ServerContext*, const v1::ReloadTreeRequest*, v1::ReloadTreeResponse*) override;

 private:
  PolicyEngine* engine_;
};

}  // namespace concepttree::services
