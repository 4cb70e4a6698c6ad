// The offline experiment runner (issue 5, "Experiment runner"): the paper's evaluation
// protocol on the simulated kitchen, for the compared methods, the ablations, the
// interpretability statistics and the intervention study.
//
//   ExperimentOptions opt = ExperimentOptions::Full({"heat-bread"});   // or Quick("heat-bread")
//   opt.out_dir = "out/exp";
//   ASSIGN_OR_RETURN(ExperimentResults r, RunExperiment(opt));
//   RETURN_IF_ERROR(WriteOutputs(r, opt.out_dir));   // results.json, report.md, PNGs, trees
//
// Per task: 5 training episodes (simulator seeds 0..4, Split::kTrain) and the paper's test
// episodes (10 / 10 / 10 / 5, seeds 0.., Split::kTest), encoded once (data.h). For every
// experiment seed s (0..seeds-1) the learners get seed s: concept-layer initialisation and
// minibatches, the tree's random_state, the SAGA shuffling. The episodes are shared by all
// seeds, so the std over seeds measures training randomness only.
//
// Methods (each with and without history):
//   VLM Policy             a VLM names the next skill from the frame (vlm_policy_method.h),
//                          when ExperimentOptions::vlm_policy names an endpoint; asked once
//   ConceptTree            concept layer on VLM labels, BCE + λ·CE (λ 0.1; Coffee 0.5), tree
//                          (entropy, balanced, max depth 7) on sigmoid concepts
//   ConceptSLC             the same concept layer, sparse linear head (glm-saga path, Wong et al.
//                          selection: sparsest point within 6 points of the best validation
//                          accuracy; validation = the last training episode)
//   VLG-CBM-style          concept layer on VLM labels with BCE only (λ = 0), its standardised
//                          logits, sparse linear head (path; the smallest-λ point with <= 5
//                          nonzero weights per class, VLG-CBM's NEC = 5), batch 512
//   Label-free-CBM-style   concept layer on simulated similarity targets (λ = 0), standardised
//                          logits, sparse linear head at Label-free CBM's λ = 7e-4, batch 256
// Ablations (with history unless said): w/o skill loss (λ = 0, depth 7); similarity target
// (similarity soft targets, task λ, depth 7); w/o history; max depth 1..10 (with and without
// history); λ ∈ {0, .05, .1, .2, .5, 1} x depth 4..10 (the best depth per λ as the paper's
// App. C). Interpretability: ConceptTree UC / IN / APL on the test decisions beside
// ConceptSLC's UC / NZW / CPS; per-path concept importance. Interventions: every wrong
// ConceptTree test decision is diagnosed and its divergent concept edited once.
//
// Thread-safety: RunExperiment is reentrant; it uses options.threads for rendering/encoding.
#pragma once

#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/experiment/data.h"
#include "common/experiment/gating.h"
#include "common/experiment/methods.h"
#include "common/experiment/vlm_policy_method.h"
#include "common/tree/tree_model.h"

namespace concepttree::experiment {

inline constexpr char kConceptTree[] = "ConceptTree";
inline constexpr char kConceptSlc[] = "ConceptSLC";
inline constexpr char kVlgCbm[] = "VLG-CBM-style";
inline constexpr char kLabelFreeCbm[] = "Label-free-CBM-style";
// In Table 1's order.
const std::vector<std::string>& MethodNames();

// Ablation settings (SettingResult::setting).
inline constexpr char kSettingFull[] = "full";
inline constexpr char kSettingNoHistory[] = "w/o history";
inline constexpr char kSettingNoSkillLoss[] = "w/o skill loss";
inline constexpr char kSettingSimilarity[] = "w/ similarity target";
inline constexpr char kSettingRawLayer[] = "paper's raw concept layer";
inline constexpr char kSettingConditionedLayer[] = "w/ standardised inputs + weight decay";
inline constexpr char kSettingInSampleConcepts[] = "tree on in-sample concepts";
// The weight decay of the conditioned layer in that ablation.
inline constexpr double kAblationWeightDecay = 0.1;

struct ExperimentOptions {
  std::vector<std::string> tasks;  // task ids in the paper's order
  int seeds = 5;
  DataOptions data;                // episodes, frame stride, threads
  // The frozen image encoder of every method (default: the embedded classic encoder).
  encoder::EncoderSpec encoder;
  int concept_steps = 1000;
  // Experiment seeds run in parallel on this many threads (each seed's learners are
  // single-threaded); 0 = one per core.
  int seed_threads = 0;
  // The concept layer's input conditioning (standardisation; PCA for features wider than
  // input.max_dim), weight decay and label smoothing. The default is the paper's raw layer
  // (measured better here, docs/RESULTS.md); the ablation runs the other recipe.
  bool condition_inputs = false;
  concept_layer::FeatureTransformOptions input;
  // < 0: pipeline::DefaultWeightDecay of the encoder kind (0.1 onnx, 0 classic).
  double weight_decay = -1.0;
  double label_smoothing = 0.0;
  // The main ConceptTree's decision modules (its trees, ConceptSLC's head) train on held-out
  // concept values (ConceptLayerConfig::held_out_decision_concepts; measured, docs/RESULTS.md);
  // false: on the layer's own reading of its training frames. The λ sweep and the other
  // ablations train on in-sample values; kSettingInSampleConcepts is the main layer in sample.
  bool held_out_decision_concepts = false;
  // With held_out_decision_concepts: the main trees take the reading that
  // pipeline::ChooseDecisionConcepts picks on the training episodes (leave one episode out),
  // per seed and history setting, instead of always the held-out one.
  bool choose_decision_concepts = false;
  int main_depth = 7;
  std::vector<int> depths = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  std::vector<double> lambdas = {0.0, 0.05, 0.1, 0.2, 0.5, 1.0};
  int lambda_depth_min = 4;
  int lambda_depth_max = 10;
  int linear_path_points = 100;
  int linear_max_rows = 20000;  // history rows for the linear heads (uniform subset)
  bool quick = false;
  std::string preset = "full";  // "full", "quick", "tiny" (recorded in the outputs)
  bool progress = true;
  bool render_trees = true;
  std::string command_line;     // recorded in the outputs
  // The VLM-policy baseline, run when vlm_policy.endpoint is set ("not run" otherwise).
  VlmPolicyOptions vlm_policy;

  // The paper's protocol on `tasks`.
  static ExperimentOptions Full(std::vector<std::string> tasks);
  // One task, 2 seeds, every 5th frame of each window (10 of 50), 50 linear path points; the
  // rest as Full (1000 concept-layer steps, all depths and λ): about a minute on 2 cores
  // (measured in docs/RESULTS.md).
  static ExperimentOptions Quick(const std::string& task);
  // Smaller still: 3 training episodes, every 10th frame, 4 test episodes, 300 steps,
  // depths 1..10 but λ depths 4..6, 12 path points.
  static ExperimentOptions Tiny(const std::string& task);
};

struct TaskInfo {
  std::string id, name;
  int num_concepts = 0, num_skills = 0, num_steps = 0;
  double lambda = 0;  // the task's skill-loss weight
  int train_episodes = 0, train_frames = 0, frames_per_window = 0;
  int test_episodes = 0, test_steps = 0;
  double data_seconds = 0, render_seconds = 0, encode_seconds = 0, method_seconds = 0;
  // Training windows: the share of window frames whose true concept vector differs from the
  // window's frame 0 (over all 50 frames of every window), and of VLM labels that are wrong.
  double window_drift = 0, label_error = 0;
  int concept_input_dim = 0;  // the concept layer's input width after conditioning
  int64_t feature_cache_hits = 0, feature_cache_misses = 0;
  std::vector<std::string> concepts;
  std::vector<std::string> classes;
};

// Per-seed values (index = seed).
using PerSeed = std::vector<double>;

// Each result names its entry by Key() (the fields before the per-seed values); one entry
// per key in ExperimentResults' lists.
struct MethodResult {
  std::string task{}, method{};
  bool history = false;
  auto Key() const { return std::tie(task, method, history); }
  PerSeed cr{}, step_accuracy{};
  PerSeed lambda{}, nonzero_weights{};  // linear heads: the selected λ and NZW per seed
  PerSeed held_out_concepts{};        // ConceptTree: 1 where its tree trained on held-out concepts
};

struct DepthPoint {
  std::string task{};
  bool history = false;
  int depth = 0;
  auto Key() const { return std::tie(task, history, depth); }
  PerSeed cr{}, step_accuracy{}, used_concepts{}, internal_nodes{}, leaves{}, path_length{};
};

struct LambdaPoint {
  std::string task{};
  double lambda = 0;
  int depth = 0;
  auto Key() const { return std::tie(task, lambda, depth); }
  PerSeed cr{};
};

struct SettingResult {
  std::string task{}, setting{};
  auto Key() const { return std::tie(task, setting); }
  PerSeed cr{}, used_concepts{}, internal_nodes{}, leaves{}, path_length{};
};

struct InterpretabilityResult {
  std::string task{};
  bool history = false;
  auto Key() const { return std::tie(task, history); }
  PerSeed tree_uc{}, tree_in{}, tree_apl{};        // ConceptTree (depth main_depth)
  PerSeed linear_uc{}, linear_nzw{}, linear_cps{};  // ConceptSLC's head
};

struct ImportanceResult {
  std::string task{};
  bool history = false;
  auto Key() const { return std::tie(task, history); }
  std::vector<PerSeed> tree_importance{};  // [concept][seed]
  std::vector<PerSeed> linear_weight{};    // [concept][seed]: Σ|w| of ConceptSLC's head
};

// How well the ConceptTree concept layer reads each concept on the test decision frames.
struct ConceptAccuracyResult {
  std::string task;
  std::vector<PerSeed> test_accuracy;   // [concept][seed]: 1[c > 0.5] == ground truth
  std::vector<double> test_true_fraction;  // [concept]: ground truth positives
  std::vector<PerSeed> train_label_accuracy;  // [concept][seed]: 1[c > 0.5] == VLM label
  std::vector<PerSeed> test_brier;            // [concept][seed]: mean (c - truth)^2
  // Concept values on the test decision paths of ConceptTree with history (main depth),
  // history copies judged against the previous decision frame's truth:
  PerSeed path_accuracy;  // share on the right side of 0.5
  PerSeed path_margin;    // mean |c - 0.5|
  std::vector<int> path_uses, path_wrong;  // [concept], summed over seeds
};

struct InterventionResult {
  std::string task{};
  bool history = false;
  auto Key() const { return std::tie(task, history); }
  int errors = 0, diagnosed = 0, fixed = 0, truth_agrees = 0;  // summed over seeds
  int single_edit = 0;  // diagnosed cases that one concept's edit fixes (summed over seeds)
  // Counterfactuals to the expert skill (the fewest concept edits, exact): how many wrong
  // decisions have one, and their edits summed (summed over seeds).
  int counterfactuals = 0, counterfactual_edits = 0;
  PerSeed fix_rate{};                                            // per seed (NaN-free: seeds with errors)
  std::vector<std::pair<int, InterventionCase>> cases{};         // (seed, case), all of them
};

struct ExperimentResults {
  ExperimentOptions options;
  std::vector<VlmPolicyRun> vlm_policy;  // per task, without and with history (when run)
  std::vector<TaskInfo> tasks;
  std::vector<MethodResult> methods;
  std::vector<DepthPoint> depth;
  std::vector<LambdaPoint> lambda;
  std::vector<SettingResult> settings;
  std::vector<InterpretabilityResult> interpretability;
  std::vector<ImportanceResult> importance;
  std::vector<ConceptAccuracyResult> concept_accuracy;
  std::vector<InterventionResult> interventions;
  std::vector<GatingResult> gating;  // ConceptTree's test decisions' uncertainty (gating.h)
  // Diagnostic (not in the paper): a tree (main depth) fit on the VLM labels themselves and
  // evaluated on the ground-truth concepts of the test decision frames, i.e. ConceptTree with
  // perfect perception; method "oracle perception".
  std::vector<MethodResult> oracle;
  std::map<std::string, tree::TreeModel> trees;  // per task: seed 0, with history, main depth
  double wall_seconds = 0;
  std::string encoder_id, encoder_version;
};

absl::StatusOr<ExperimentResults> RunExperiment(const ExperimentOptions& options);

// DIR/results.json, DIR/report.md, DIR/depth_ablation.png, DIR/tree_complexity.png,
// DIR/concept_importance_<task>.png, DIR/tree_<task>.dot (+ .png when Graphviz is installed).
absl::Status WriteOutputs(const ExperimentResults& results, const std::string& out_dir);

// Pieces of WriteOutputs (tests use them).
std::string ResultsJson(const ExperimentResults& results);
std::string ReportMarkdown(const ExperimentResults& results, const std::vector<std::string>& notes);
absl::Status WritePlots(const ExperimentResults& results, const std::string& out_dir,
                        std::vector<std::string>* written);

}  // namespace concepttree::experiment
