// The policy engine: the active tree per task, decisions with their paths, the
// per-episode history c_{t-1}, explanation, intervention and diagnosis. No gRPC: the
// peers (model source, concept inference, decision store) come in as a Backend.
//
//   PolicyEngine engine(backend);
//   ASSIGN_OR_RETURN(v1::Decision d, engine.Predict(request));
//
// Thread-safety: all methods are thread-safe; models are swapped atomically and
// in-flight requests keep theirs.
#pragma once

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "common/pipeline/concept_tree.h"
#include "common/tree/path_region.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/policy.pb.h"
#include "services/common/active_models.h"
#include "concepttree/v1/concept.pb.h"
#include "services/common/model_source.h"

namespace concepttree::services {

struct PolicyBackend {
  ModelSource* models = nullptr;
  // Concepts of a frame from the concept service, with the given model version (and the
  // concept service's own timings).
  std::function<absl::StatusOr<v1::InferResponse>(const v1::Frame&, const std::string& task,
                                                  const std::string& version)>
      infer;
  std::function<absl::Status(const v1::Decision&)> put_decision;
  std::function<absl::StatusOr<v1::Decision>(const std::string& id)> get_decision;
  std::function<absl::Status(const v1::Intervention&)> put_intervention;
};

struct PolicyModel {
  std::string version;
  std::string task;
  pipeline::ConceptTreePolicy policy;
};

class PolicyEngine {
 public:
  explicit PolicyEngine(PolicyBackend backend)
      : backend_(std::move(backend)), models_(backend_.models, &PolicyEngine::Build, 16) {}

  // version empty: the task's active model (loaded on first use).
  absl::StatusOr<std::shared_ptr<const PolicyModel>> Model(const std::string& task, const std::string& version) {
    return models_.Get(task, version);
  }
  // Re-reads the task's active model and swaps it in (ReloadTree).
  absl::StatusOr<std::shared_ptr<const PolicyModel>> Reload(const std::string& task) { return models_.Reload(task); }
  // Follows an activation made through another replica (ActiveModelRefresh, every replica).
  RefreshResult RefreshActive() { return models_.RefreshActive(); }

  // `timings` (optional) receives the concept service's hops, concept_ms, tree_ms, store_ms.
  absl::StatusOr<v1::Decision> Predict(const v1::PredictRequest& req, v1::DecisionTimings* timings = nullptr);
  absl::StatusOr<v1::Decision> Explain(const std::string& decision_id);
  absl::StatusOr<v1::Intervention> Intervene(const v1::InterveneRequest& req);
  absl::StatusOr<v1::DiagnoseResponse> Diagnose(const v1::DiagnoseRequest& req);
  // The fewest concept edits (then the smallest total change) that make the decision's tree
  // choose req.skill (common/tree/counterfactual.h); computed, not stored.
  absl::StatusOr<v1::CounterfactualResponse> Counterfactual(const v1::CounterfactualRequest& req);
  absl::StatusOr<v1::ExportResponse> Export(const v1::ExportRequest& req);
  // Forgets an episode's c_{t-1}.
  void ResetEpisode(const std::string& episode_id);
  // Episodes whose c_{t-1} is kept (at most kMaxEpisodeHistories, oldest dropped first).
  size_t episode_histories() const;
  static constexpr size_t kMaxEpisodeHistories = 10000;

 private:
  static absl::StatusOr<std::shared_ptr<const PolicyModel>> Build(const v1::GetModelResponse& m);
  absl::StatusOr<std::vector<double>> DecisionInput(const PolicyModel& m, const v1::Decision& d) const;
  static v1::ConceptEdit EditProto(const pipeline::ConceptTreePolicy& policy, const tree::ConceptEdit& edit,
                                   double before);

  PolicyBackend backend_;
  ActiveModels<PolicyModel> models_;
  mutable std::mutex mu_;  // guards history_
  struct EpisodeHistory {
    std::string model_version;
    Eigen::VectorXd previous;
  };
  std::map<std::string, EpisodeHistory> history_;
  std::deque<std::string> history_order_;  // insertion order of history_'s keys
};

// Fills a Decision's path / skill / distribution from a pipeline decision.
void FillDecision(const pipeline::PolicyDecision& pd, const pipeline::ConceptTreePolicy& p, v1::Decision* out);
v1::DecisionPath ToPathProto(const pipeline::PolicyDecision& pd);

}  // namespace concepttree::services
