// The compared methods on one task's in-memory data (common/experiment/data.h): concept
// layers trained with different targets, the decision-tree head (ConceptTree), sparse linear
// heads (ConceptSLC, VLG-CBM-style, Label-free-CBM-style), their evaluation under the paper's
// protocol, and the intervention study.
//
//   ConceptLayerConfig cfg{.target = ConceptTarget::kVlmLabels, .lambda = 0.1, .seed = s};
//   ASSIGN_OR_RETURN(ConceptOutputs c, TrainConceptOutputs(data, cfg));
//   ASSIGN_OR_RETURN(TreeRows rows, BuildTreeRows(data, c.train_c, /*history=*/true));
//   ASSIGN_OR_RETURN(TreeRun t, FitAndEvaluateTree(data, rows, c.test_c, /*depth=*/7, s));
//   ASSIGN_OR_RETURN(LinearRun l, FitAndEvaluateLinear(data, c.train_c, c.test_c, true, WongHead(s)));
//   ASSIGN_OR_RETURN(InterventionSummary iv, StudyInterventions(data, t));
//
// Evaluation (paper Sec. 4.1, App. H): each test episode runs the expert sequence; at step k
// the policy sees the decision frame of step k (and, with history, the concepts of the
// decision frame of step k-1; the first step copies c_t), its prediction is recorded and the
// expert skill is executed whatever it was. CR = longest correct prefix / T.
//
// Why the experiment trains concept layers here and not through pipeline::TrainConceptTree:
// the protocol reuses one layer's outputs for several heads (the tree with and without
// history, ConceptSLC, the ablations) and trains layers on other targets (similarity for
// Label-free-CBM-style), on conditioned or augmented rows kept once per task. Both paths run
// the same concept_layer::Train and the same tree learner (FitTreeOnConcepts' rows); the
// method's defaults (pipeline::DefaultWeightDecay, the task's λ and depth) come from one place.
//
// Thread-safety: all functions are reentrant (pure over their arguments).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "absl/status/statusor.h"
#include "common/concept/concept_layer.h"
#include "common/concept/feature_transform.h"
#include "common/experiment/data.h"
#include "common/linear/sparse_linear.h"
#include "common/metrics/episode_metrics.h"
#include "common/metrics/interpretability.h"
#include "common/tree/diagnosis.h"
#include "common/tree/tree_learner.h"
#include "common/tree/tree_model.h"

namespace concepttree::experiment {

// ---------------------------------------------------------------------------------------
// Concept layers.

enum class ConceptTarget {
  kVlmLabels,   // the simulated VLM's 0/1 labels (ConceptTree, ConceptSLC, VLG-CBM-style)
  kSimilarity,  // simulated CLIP similarities as soft targets (Label-free-CBM-style, ablation)
};
std::string ConceptTargetName(ConceptTarget t);  // "vlm" / "similarity"

struct ConceptLayerConfig {
  ConceptTarget target = ConceptTarget::kVlmLabels;
  double lambda = 0.1;  // weight of the skill loss (0: BCE only)
  int steps = 1000;     // Adam steps (lr 1e-3, batch 512 as the paper)
  uint32_t seed = 0;
  // Input conditioning fitted on the training features (feature_transform.h), folded into
  // the layer; null = the raw features, as the paper's layer reads them.
  const struct ConditionedInputs* inputs = nullptr;
  double weight_decay = 0.0;     // L2 on W (Adam weight_decay)
  double label_smoothing = 0.0;  // targets y (1 - eps) + eps / 2
  bool use_augmented = true;     // train on TaskData's augmented copies too (if any)
  // Also compute held-out concepts for the decision module (ConceptOutputs::decision_c):
  // each training episode's frames read by a layer trained on the other episodes
  // (concept/held_out.h), so the tree or linear head sees the concept layer's errors on
  // scenes it did not train on. Costs one layer per training episode more.
  bool held_out_decision_concepts = false;
};

// A trained concept layer and its outputs on every training frame and test decision frame.
struct ConceptOutputs {
  ConceptLayerConfig config;
  concept_layer::ConceptLayer layer;
  Eigen::MatrixXd train_c, train_u;  // N x M: concepts sigmoid(u) and calibrated logits u
  Eigen::MatrixXd test_c, test_u;    // S x M
  // What the decision module (tree, ConceptSLC's head) trains on: train_c, or the held-out
  // concepts (N x M) with ConceptLayerConfig::held_out_decision_concepts.
  Eigen::MatrixXd decision_c;
  double train_bce = 0, train_ce = 0;
  double seconds = 0;
};

// Label-free CBM learns its concept projection from CLIP image-text similarities with a
// cos^3 loss that is invariant to each concept's offset and scale. Our trainer has a BCE
// loss, so the similarities become soft targets in (0, 1) with the same invariance:
// target = sigmoid((s - mean_k) / std_k), standardised per concept over the training
// frames (a constant concept gives 0.5).
Eigen::MatrixXd SimilarityTargets(const Eigen::MatrixXd& similarity);

// One task's conditioned concept-layer inputs, computed once for all seeds and settings
// (fitting and applying the transform is the costly part for wide features).
struct ConditionedInputs {
  concept_layer::FeatureTransform transform;
  Eigen::MatrixXd train, aug;  // transform.Apply(train_features), transform.Apply(train_aug_features)
};
absl::StatusOr<ConditionedInputs> ConditionInputs(const TaskData& data,
                                                  const concept_layer::FeatureTransformOptions& options);

// The concept layer of common/concept (BCE + λ·CE, Adam, the paper's settings), trained on
// all training frames with the task's sorted skill ids (as pipeline::TrainConceptTree).
absl::StatusOr<ConceptOutputs> TrainConceptOutputs(const TaskData& data, const ConceptLayerConfig& config);

// ---------------------------------------------------------------------------------------
// Evaluation.

struct Evaluation {
  std::vector<metrics::EpisodeResult> episodes;  // class ids (TaskData::classes)
  double cr = 0;             // mean completion rate over the test episodes
  double step_accuracy = 0;  // pooled over all test steps
};

// Scores per-step predictions (one per test step, in test order) against the expert.
absl::StatusOr<Evaluation> Evaluate(const TaskData& data, const std::vector<int>& predicted);

// The head's input for every test step (rows of test_x): c_t, or [c_{t-1}, c_t] with the
// first step of each episode copying c_t.
Eigen::MatrixXd TestInputs(const TaskData& data, const Eigen::MatrixXd& test_x, bool history);

// ---------------------------------------------------------------------------------------
// ConceptTree: the decision-tree head.

// Tree training rows from per-frame concepts (N x M), built once and reused across depths:
// per frame without history, the Cartesian rows [c_{t-1}, c_t] with it (tree/history.h).
struct TreeRows {
  tree::TrainingSet rows;
  bool history = false;
};
absl::StatusOr<TreeRows> BuildTreeRows(const TaskData& data, const Eigen::MatrixXd& train_concepts, bool history);
// The training episodes' windows with their frames' concept rows of `train_concepts`.
absl::StatusOr<std::vector<tree::Episode>> ConceptEpisodes(const TaskData& data, const Eigen::MatrixXd& train_concepts);

struct TreeRun {
  tree::TreeModel model;
  bool history = false;
  int depth = 0;
  Evaluation eval;
  std::vector<std::vector<double>> inputs;  // per test step: the tree input
  std::vector<tree::DecisionPath> paths;    // per test step
  metrics::TreeStats stats;                 // UC / IN / APL on the test decisions
  int leaves = 0;
  std::vector<double> importance;           // per concept (history copies merged)
  double seconds = 0;
};

absl::StatusOr<TreeRun> FitAndEvaluateTree(const TaskData& data, const TreeRows& rows,
                                           const Eigen::MatrixXd& test_concepts, int max_depth, uint32_t seed);

// ---------------------------------------------------------------------------------------
// Sparse linear heads (glm-saga style elastic net, common/linear).

struct LinearConfig {
  enum class Selection {
    kWongTolerance,      // ConceptSLC: path; sparsest point within `tolerance` of the best
                         // validation accuracy (Wong et al. 2021); validation = last
                         // training episode, the path is fit on the others
    kConceptsPerClass,   // VLG-CBM-style: path on all episodes; the smallest-λ point with at
                         // most `max_concepts_per_class` nonzero weights per class (NEC = 5)
    kFixedLambda,        // Label-free-CBM-style: one fit at `lambda` on all episodes
  };
  Selection selection = Selection::kWongTolerance;
  double tolerance = 0.06;
  double max_concepts_per_class = 5.0;
  double lambda = 7e-4;
  double alpha = 0.99;
  double learning_rate = 0.1;
  int batch_size = 256;
  int path_points = 100;
  double path_epsilon = 1e-3;
  int max_epochs = 1000;
  // History rows are the Cartesian product of consecutive windows, as for the tree; above
  // this many rows a uniform random subset of this size is kept (0: all).
  int max_rows = 0;
  uint32_t seed = 0;
};
std::string SelectionName(LinearConfig::Selection s);

struct LinearRun {
  linear::SparseLinearModel model;
  bool history = false;
  Evaluation eval;
  linear::SparsityStats stats;  // UC / NZW / CPS (history copies merged for UC)
  double lambda = 0;
  int path_index = -1;          // -1 for a fixed-λ fit
  int path_size = 0;
  int train_rows = 0;
  std::vector<double> concept_weight;  // per concept: Σ |w| over classes and copies
  double seconds = 0;
};

absl::StatusOr<LinearRun> FitAndEvaluateLinear(const TaskData& data, const Eigen::MatrixXd& train_x,
                                               const Eigen::MatrixXd& test_x, bool history,
                                               const LinearConfig& config);

// Training rows for a linear head (exposed for tests): per frame, or Cartesian history rows;
// `episodes` selects training episodes (empty: all).
linear::LabeledData LinearRows(const TaskData& data, const Eigen::MatrixXd& train_x, bool history,
                               const std::vector<int>& episodes, int max_rows, uint64_t seed);

// ---------------------------------------------------------------------------------------
// Intervention study (paper Sec. 4.4, App. F).

struct InterventionCase {
  int episode = 0, step = 0;  // test episode index, 0-based step
  std::string expected, predicted;
  bool diagnosed = false;     // false: no leaf predicts the expected skill
  std::string concept_name;   // the divergent node's concept
  bool is_history = false;    // the c_{t-1} copy
  double value = 0, threshold = 0, suggested = 0;
  int edits = 0;              // concepts edited to reach the target leaf (1: the divergent one alone)
  int counterfactual_edits = -1;  // fewest concept edits to the expert skill (-1: no leaf has it)
  std::string after;          // prediction after the edits
  bool fixed = false;
  int truth = -1;             // ground truth of that concept at that frame (0/1)
  bool truth_agrees = false;  // the divergent concept's suggested value, read at 0.5, is its ground truth
  // The decision paths before and after the edit, one predicate per node:
  // "bread_inside_microwave <= 0.578 (0.555)" / "prev_door_open > 0.412 (0.903)".
  std::vector<std::string> path_before, path_after;
};

// One predicate of a decision path in that notation.
std::string FormatPathStep(const tree::PathStep& step);

struct InterventionSummary {
  int errors = 0;
  int diagnosed = 0;
  int fixed = 0;
  int truth_agrees = 0;
  int single_edit = 0;
  int counterfactuals = 0, counterfactual_edits = 0;  // wrong decisions with one; their edits summed
  std::vector<InterventionCase> cases;
};

// For every wrong test decision of `run`: Diagnose (tree/diagnosis.h), apply its edits
// (the divergent concept inside the target path's interval, and any other concept that path
// needs), recompute the decision.
absl::StatusOr<InterventionSummary> StudyInterventions(const TaskData& data, const TreeRun& run);

}  // namespace concepttree::experiment
