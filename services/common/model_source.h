// Where services get models from: the store (by version, or a task's active model).
// The interface keeps the engines (concept_core, policy_core) free of gRPC.
//
//   StoreModelSource src(store_stub, 5000);
//   ASSIGN_OR_RETURN(v1::GetModelResponse m, src.Fetch("heat-bread", ""));   // active
//
// Thread-safety: implementations are thread-safe.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "concepttree/v1/store.pb.h"

namespace concepttree::services {

class ModelSource {
 public:
  virtual ~ModelSource() = default;
  // version empty: the task's active model.
  virtual absl::StatusOr<v1::GetModelResponse> Fetch(const std::string& task, const std::string& version) = 0;
};

}  // namespace concepttree::services
