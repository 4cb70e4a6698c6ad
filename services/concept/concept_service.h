// gRPC handlers of concepttree.v1.ConceptService: validate, delegate to ConceptEngine.
// Thread-safety: thread-safe (the engine is).
#pragma once

#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/concept/concept_core.h"

namespace concepttree::services {

class ConceptServiceImpl final : public v1::ConceptService::Service {
 public:
  // `store` serves stored frames (Infer with a frame id and no image).
  ConceptServiceImpl(ConceptEngine* engine, std::shared_ptr<v1::StoreService::StubInterface> store, int deadline_ms)
      : engine_(engine), store_(std::move(store)), deadline_ms_(deadline_ms) {}

  grpc::Status Infer(grpc::ServerContext* ctx, const v1::InferRequest* req, v1::InferResponse* resp) override;
  grpc::Status InferBatch(grpc::ServerContext* ctx, const v1::InferBatchRequest* req,
                          v1::InferBatchResponse* resp) override;
  grpc::Status GetLoadedModel(grpc::ServerContext* ctx, const v1::GetLoadedModelRequest* req,
                              v1::GetLoadedModelResponse* resp) override;
  grpc::Status ReloadModel(grpc::ServerContext* ctx, const v1::ReloadModelRequest* req,
                           v1::ReloadModelResponse* resp) override;

 private:
  absl::StatusOr<v1::Frame> Resolve(const v1::Frame& f);
  ConceptEngine* engine_;
  std::shared_ptr<v1::StoreService::StubInterface> store_;
  int deadline_ms_;
};

}  // namespace concepttree::services
