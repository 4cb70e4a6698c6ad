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
  absl::StatusOr<std::string> ActiveVersion(const std::string& task) override {
    v1::ListModelsRequest req;
    req.set_task(task);
    auto r = Call("store.ListModels", deadline_ms_, *store_, &v1::StoreService::StubInterface::ListModels, req);
    if (!r.ok()) return r.status();
    for (const auto& m : r->models())
      if (m.active()) return m.model_version();
    return absl::NotFoundError("task " + task + " has no active model");
  }

 private:
  std::shared_ptr<v1::StoreService::StubInterface> store_;
  int deadline_ms_;
};

}  // namespace concepttree::services
