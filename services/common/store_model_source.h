// ModelSource backed by the store service.
#pragma once

#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/model_source.h"
#include "services/common/rpc.h"

namespace concepttree::services {

class StoreModelSource : public ModelSource {
 public:
  StoreModelSource(std::shared_ptr<v1::StoreService::StubInterface> store, int deadline_ms)
      : store_(std::move(store)), deadline_ms_(deadline_ms) {}
  absl::StatusOr<v1::GetModelResponse> Fetch(const std::string& task, const std::string& version) override {
    v1::GetModelRequest req;
    req.set_task(task);
    req.set_model_version(version);
    return Call("store.GetModel", deadline_ms_, *store_, &v1::StoreService::StubInterface::GetModel, req);
  }

 private:
  std::shared_ptr<v1::StoreService::StubInterface> store_;
  int deadline_ms_;
};

}  // namespace concepttree::services
