// LabelerService handlers and the engine's store backend over gRPC.
#pragma once

#include <memory>

#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/labeler/labeler_core.h"

namespace concepttree::services {

LabelerBackend MakeGrpcLabelerBackend(std::shared_ptr<v1::StoreService::StubInterface> store, int deadline_ms);

class LabelerServiceImpl final : public v1::LabelerService::Service {
 public:
  explicit LabelerServiceImpl(LabelerEngine* engine) : engine_(engine) {}
  grpc::Status StartLabeling(grpc::ServerContext*, const v1::StartLabelingRequest*, v1::StartLabelingResponse*) override;
  grpc::Status WatchLabeling(grpc::ServerContext*, const v1::WatchLabelingRequest*,
                             grpc::ServerWriter<v1::WatchLabelingResponse>*) override;
  grpc::Status GetLabeling(grpc::ServerContext*, const v1::GetLabelingRequest*, v1::GetLabelingResponse*) override;
  grpc::Status CancelLabeling(grpc::ServerContext*, const v1::CancelLabelingRequest*, v1::CancelLabelingResponse*) override;

 private:
  LabelerEngine* engine_;
};

}  // namespace concepttree::services
