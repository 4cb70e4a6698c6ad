// The whole ConceptTree method as one library: training (concept layer + tree) from
// encoder features and concept labels, and the policy that turns a feature vector into
// a skill with its decision path. The services, the experiment runner and the CLI share
// it; it has no gRPC.
//
//   std::vector<EpisodeData> eps = ...;   // per skill window: features, labels, skill
//   ASSIGN_OR_RETURN(v1::ModelFile mf, TrainConceptTree(eps, concepts, task,
//                                                       DescribeEncoder(*enc, spec), opts));
//   ASSIGN_OR_RETURN(ConceptTreePolicy policy, ConceptTreePolicy::Load(mf));
//   ASSIGN_OR_RETURN(Eigen::VectorXd c, policy.Concepts(features));
//   PolicyDecision d = policy.Decide(c, previous_c_or_null);
//
// Thread-safety: a const ConceptTreePolicy may be shared; training is reentrant.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "absl/status/statusor.h"
#include "common/concept/concept_layer.h"
#include "common/concept/feature_transform.h"
#include "common/concept/trainer.h"
#include "common/tree/diagnosis.h"
#include "common/tree/tree_learner.h"
#include "common/tree/tree_model.h"
#include "concepttree/v1/model.pb.h"

namespace concepttree::pipeline {

// One skill window of a training episode.
struct WindowData {
  std::string skill;
  Eigen::MatrixXd features;  // frames x d (encoder output)
  Eigen::MatrixXd labels;    // frames x M concept labels in {0,1} (the VLM's, copied from frame 0)
};

struct EpisodeData {
  std::string episode_id;
  std::vector<WindowData> windows;
};

struct TrainStage {
  std::string stage;  // "concept_layer", "concepts", "tree"
  int step = 0;
  int total_steps = 0;
  double loss = 0;
};

struct TrainOptions {
  double lambda = 0.1;   // skill-loss weight (paper: 0.1; Coffee 0.5)
  int steps = 1000;      // concept-layer Adam steps
  int batch_size = 512;
  double learning_rate = 1e-3;
  bool history = true;
  // The concept layer's input conditioning (feature_transform.h, folded into the saved
  // layer), weight decay and label smoothing. Default: the paper's raw layer (measured better,
  // docs/RESULTS.md).
  bool condition_inputs = false;
  concept_layer::FeatureTransformOptions input;
  double weight_decay = 0.0;
  double label_smoothing = 0.0;
  // The tree may train on held-out concept values: each episode's frames read by a concept
  // layer trained on the other episodes (concept/held_out.h; one layer per episode more, needs
  // two episodes or more). false (the default, the paper's reading): on the final layer's
  // reading of its own training frames. Measured, docs/RESULTS.md: held-out helps
  // Fruits-Snacks and Heat-Bread and hurts Cola.
  bool held_out_decision_concepts = false;
  // With held_out_decision_concepts: pick held-out or in-sample by ChooseDecisionConcepts
  // instead of always held-out.
  bool choose_decision_concepts = false;
  tree::TreeOptions tree;  // entropy, balanced, depth 7
  uint32_t seed = 0;
  std::function<void(const TrainStage&)> on_progress;
  const std::atomic<bool>* cancel = nullptr;
};

// Trains the concept layer on every frame, computes the concepts the tree trains on (in sample
// by default, the paper's reading; held out per episode with
// TrainOptions::held_out_decision_concepts), builds the tree rows
// ([c_{t-1}, c_t] Cartesian rows with history) and fits the tree.
absl::StatusOr<v1::ModelFile> TrainConceptTree(const std::vector<EpisodeData>& episodes,
                                               const std::vector<std::string>& concept_names,
                                               const std::string& task, const v1::EncoderInfo& encoder,
                                               const TrainOptions& options);

// Fits only the tree on given concept vectors (e.g. for ablations or a changed depth).
absl::StatusOr<tree::TreeModel> FitTreeOnConcepts(const std::vector<std::vector<tree::SkillWindow>>& episodes,
                                                  const std::vector<std::string>& concept_names, bool history,
                                                  const tree::TreeOptions& options);

// Which reading of the training frames the tree should train on, chosen on the training data
// alone: for every episode e, a tree fitted on the other episodes' in-sample readings and one
// fitted on their held-out readings each decide e's decision frames (the first frame of each
// window, read by the layer trained without e); the held-out reading wins when its trees get
// more of those decisions right (ties: in-sample). Returns whether held-out wins, and the two
// accuracies. Needs at least two episodes of equal shapes in both readings.
struct DecisionConceptsChoice {
  bool held_out = false;
  double in_sample_accuracy = 0;
  double held_out_accuracy = 0;
};
absl::StatusOr<DecisionConceptsChoice> ChooseDecisionConcepts(
    const std::vector<std::vector<tree::SkillWindow>>& in_sample,
    const std::vector<std::vector<tree::SkillWindow>>& held_out, const std::vector<std::string>& concept_names,
    bool history, const tree::TreeOptions& options);

// The concept layer's weight decay measured best per encoder kind (docs/RESULTS.md): 0.1 for
// ONNX CNN features (their 10^4-d pyramid otherwise memorises the VLM's label noise), 0 for
// the classic encoder (its small-scale features would be squashed towards 0.5).
double DefaultWeightDecay(std::string_view encoder_kind);

void ConceptLayerToProto(const concept_layer::ConceptLayer& layer, v1::ConceptLayerParams* out);
absl::StatusOr<concept_layer::ConceptLayer> ConceptLayerFromProto(const v1::ConceptLayerParams& p);

// One decision: the tree path with each step's concept resolved.
struct PolicyStep {
  tree::PathStep step;
  std::string concept_name;  // without the history prefix
  bool is_history = false;
};
struct PolicyDecision {
  std::string skill;
  int skill_index = 0;
  tree::DecisionPath path;
  std::vector<PolicyStep> steps;
  std::vector<double> leaf_distribution;  // per class, sums to 1
  std::vector<double> input;              // the tree input ([c_{t-1}, c_t] or c_t)
};

class ConceptTreePolicy {
 public:
  static absl::StatusOr<ConceptTreePolicy> Load(const v1::ModelFile& model);

  // Concept values of one feature vector (needs a concept layer in the model).
  absl::StatusOr<Eigen::VectorXd> Concepts(const std::vector<float>& features) const;
  absl::StatusOr<Eigen::MatrixXd> ConceptsBatch(const Eigen::MatrixXd& features) const;

  // With history and no previous concepts (the first step), c_t is copied as c_{t-1}.
  absl::StatusOr<PolicyDecision> Decide(const Eigen::VectorXd& concepts, const Eigen::VectorXd* previous) const;
  // Recomputes a decision on an edited tree input.
  PolicyDecision DecideOnInput(const std::vector<double>& input) const;
  // Feature index of a concept's current or history copy, or -1.
  int FeatureIndex(const std::string& concept_name, bool history_copy) const;

  const tree::TreeModel& tree() const { return tree_; }
  const std::vector<std::string>& concept_names() const { return concept_names_; }
  bool history() const { return history_; }
  bool has_concept_layer() const { return layer_.has_value(); }
  const v1::ModelFile& model() const { return model_; }

 private:
  v1::ModelFile model_;
  tree::TreeModel tree_;
  std::optional<concept_layer::ConceptLayer> layer_;
  std::vector<std::string> concept_names_;
  bool history_ = false;
};

}  // namespace concepttree::pipeline
