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
#include <vector>

#include "absl/status/statusor.h"
#include "concepttree/v1/store.pb.h"

namespace concepttree::services {

// What one refresh of a replica's active models did (the engines' RefreshActive): the tasks
// whose model was swapped ("task: old -> new") and the first error.
struct RefreshResult {
  std::vector<std::string> swapped;
  absl::Status error;
};

class ModelSource {
 public:
  virtual ~ModelSource() = default;
  // version empty: the task's active model.
  virtual absl::StatusOr<v1::GetModelResponse> Fetch(const std::string& task, const std::string& version) = 0;
  // The version of the task's active model (replicas compare it with the one they serve). The
  // default fetches the whole model; a source with a cheaper way overrides it.
  virtual absl::StatusOr<std::string> ActiveVersion(const std::string& task) {
    auto m = Fetch(task, "");
    if (!m.ok()) return m.status();
    return m->info().model_version();
  }
};

}  // namespace concepttree::services
