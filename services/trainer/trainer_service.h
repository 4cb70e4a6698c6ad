// gRPC handlers of concepttree.v1.TrainerService over TrainerEngine, and the backend that
// reaches the store and tells the concept and policy services to switch models.
// Thread-safety: thread-safe.
#pragma once

#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"
#include "services/trainer/trainer_core.h"

namespace concepttree::services {

TrainerBackend MakeGrpcTrainerBackend(std::shared_ptr<v1::StoreService::StubInterface> store,
                                      std::shared_ptr<v1::ConceptService::StubInterface> concept_stub,
                                      std::shared_ptr<v1::PolicyService::StubInterface> policy, int deadline_ms);

class TrainerServiceImpl final : public v1::TrainerService::Service {
 public:
  explicit TrainerServiceImpl(TrainerEngine* engine) : engine_(engine) {}
  grpc::Status StartTraining(grpc::ServerContext*, const v1::StartTrainingRequest*, v1::StartTrainingResponse*) override;
  grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest*, grpc::ServerWriter<v1::WatchJobResponse>*) override;
  grpc::Status CancelJob(grpc::ServerContext*, const v1::CancelJobRequest*, v1::CancelJobResponse*) override;
  grpc::Status GetJob(grpc::ServerContext*, const v1::GetJobRequest*, v1::GetJobResponse*) override;
  grpc::Status DeployModel(grpc::ServerContext*, const v1::DeployModelRequest*, v1::DeployModelResponse*) override;

 private:
  TrainerEngine* engine_;
};

}  // namespace concepttree::services
