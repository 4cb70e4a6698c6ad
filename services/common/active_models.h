// The models an engine serves: each task's active model, swapped atomically when another is
// activated, and models asked for by version (least recently used dropped first). Requests in
// flight keep the model they started with (shared_ptr), so a swap never fails or drops one.
// One implementation for the concept and the policy engine.
//
//   ActiveModels<PolicyModel> models(&source, [](const v1::GetModelResponse& m) { return Build(m); }, 16);
//   ASSIGN_OR_RETURN(auto m, models.Get("heat-bread", ""));   // the active model, loaded on first use
//   models.RefreshActive();                                    // follow an activation made elsewhere
//
// M needs a `version` member. Thread-safety: all methods are thread-safe.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "common/util/lru_cache.h"
#include "services/common/model_source.h"

namespace concepttree::services {

template <typename M>
class ActiveModels {
 public:
  using Builder = std::function<absl::StatusOr<std::shared_ptr<const M>>(const v1::GetModelResponse&)>;
  ActiveModels(ModelSource* source, Builder build, int by_version_capacity)
      : source_(source), build_(std::move(build)), by_version_(by_version_capacity) {}

  // version empty: the task's active model (loaded on first use).
  absl::StatusOr<std::shared_ptr<const M>> Get(const std::string& task, const std::string& version) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (version.empty()) {
        if (auto it = active_.find(task); it != active_.end()) return it->second;
      } else {
        if (const auto* m = by_version_.Find(version)) return *m;
        for (const auto& [t, m] : active_)
          if (m->version == version) return m;
      }
    }
    if (version.empty()) return Reload(task);
    auto fetched = source_->Fetch(task, version);
    if (!fetched.ok()) return fetched.status();
    auto built = build_(*fetched);
    if (!built.ok()) return built.status();
    std::lock_guard<std::mutex> lock(mu_);
    by_version_.Put(version, *built);
    return *built;
  }

  // Re-reads the task's active model from the source and swaps it in.
  absl::StatusOr<std::shared_ptr<const M>> Reload(const std::string& task) {
    if (task.empty()) return absl::InvalidArgumentError("task is required");
    auto fetched = source_->Fetch(task, "");
    if (!fetched.ok()) return fetched.status();
    auto built = build_(*fetched);
    if (!built.ok()) return built.status();
    std::lock_guard<std::mutex> lock(mu_);
    active_[task] = *built;
    return *built;
  }

  // For every task loaded here, asks the source which model is active and swaps in a newly
  // activated one (ActiveModelRefresh calls it periodically on every replica).
  RefreshResult RefreshActive() {
    std::vector<std::pair<std::string, std::string>> loaded;  // task, version
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [task, m] : active_) loaded.emplace_back(task, m->version);
    }
    RefreshResult r;
    for (const auto& [task, version] : loaded) {
      auto active = source_->ActiveVersion(task);
      if (!active.ok()) {
        r.error.Update(active.status());
        continue;
      }
      if (*active == version) continue;
      auto swapped = Reload(task);
      if (!swapped.ok()) {
        r.error.Update(swapped.status());
        continue;
      }
      r.swapped.push_back(absl::StrCat(task, ": ", version, " -> ", (*swapped)->version));
    }
    return r;
  }

 private:
  ModelSource* const source_;
  const Builder build_;
  std::mutex mu_;
  std::map<std::string, std::shared_ptr<const M>> active_;  // by task
  util::LruCache<std::string, std::shared_ptr<const M>> by_version_;
};

}  // namespace concepttree::services
