#include "common/experiment/seed_study.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "absl/strings/str_cat.h"
#include "common/experiment/seed_results.h"
#include "common/pipeline/concept_tree.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment::internal {
namespace {

bool Contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

int64_t ConceptLayerUnits(const ExperimentOptions& o, int frames) {
  return std::max<int64_t>(1, static_cast<int64_t>(o.concept_steps) * std::min(frames, 512) / 1500);
}

int64_t PathUnits(int64_t rows, int features, int points) { return 20 + rows * features * points / 10000 / 10; }

int64_t HistoryRowsEstimate(const sim::TaskSpec& t, const ExperimentOptions& o, int fpw) {
  return static_cast<int64_t>(o.data.train_episodes) * t.num_steps() * fpw * fpw;
}

}  // namespace

int64_t TreeUnits(int64_t rows, int features) { return std::max<int64_t>(1, rows * features / 20000); }

int64_t SeedUnits(const sim::TaskSpec& t, const ExperimentOptions& o) {
  const int fpw = static_cast<int>(KeptFrames(o.data.window_frames, o.data.frame_stride).size());
  const int frames = o.data.train_episodes * t.num_steps() * fpw;
  const int m = t.num_concepts();
  const int64_t hrows = HistoryRowsEstimate(t, o, fpw);
  const int lambda_depths = std::max(0, o.lambda_depth_max - o.lambda_depth_min + 1);
  int64_t u = 0;
  u += ConceptLayerUnits(o, frames) * (static_cast<int64_t>(o.lambdas.size()) + 3 +
                                       (o.held_out_decision_concepts ? o.data.train_episodes : 0));
  u += TreeUnits(hrows, 2 * m) * static_cast<int64_t>(o.depths.size() + o.lambdas.size() * lambda_depths + 3);
  u += TreeUnits(frames, m) * static_cast<int64_t>(o.depths.size());
  const int64_t lrows = std::min<int64_t>(hrows, o.linear_max_rows > 0 ? o.linear_max_rows : hrows);
  u += 2 * PathUnits(lrows, 2 * m, o.linear_path_points) + 2 * PathUnits(frames, m, o.linear_path_points);
  u += PathUnits(lrows, 2 * m, 10) + PathUnits(frames, m, 10);
  return u;
}


// Everything one seed of one task produces, before it is filed into the results: each concept
// layer trained once, the trees and heads fitted on it.
class SeedStudy::Runner {
 public:
  // `main_lambda`: the task's λ; its VLM-label layer is the main ConceptTree's, the one whose
  // decision modules train on held-out concepts (ExperimentOptions::held_out_decision_concepts).
  Runner(const ExperimentOptions& o, const TaskData& d, const ConditionedInputs* inputs, double main_lambda,
             uint32_t seed, ProgressBar* bar, std::string label)
      : o_(o), d_(d), inputs_(inputs), main_lambda_(main_lambda), seed_(seed), bar_(bar), label_(std::move(label)) {}

  // `alternative`: the other concept-layer recipe of the ablation (kSettingOtherLayer): the
  // conditioned layer (standardised inputs, weight decay 0.1) when the main one is the
  // paper's raw layer, and the raw layer (no conditioning, decay, smoothing or augmentation)
  // when the main one is conditioned.
  absl::StatusOr<const ConceptOutputs*> Concepts(ConceptTarget target, double lambda, bool alternative = false) {
    const auto key = std::make_pair(static_cast<int>(target) + (alternative ? 10 : 0), lambda);
    auto it = cache_.find(key);
    if (it != cache_.end()) return &it->second;
    bar_->SetLabel(absl::StrCat(label_, ": concept layer (", ConceptTargetName(target), ", lambda ", lambda, ")"));
    ConceptLayerConfig cfg;
    cfg.target = target;
    cfg.lambda = lambda;
    cfg.steps = o_.concept_steps;
    cfg.seed = seed_;
    const bool conditioned = o_.condition_inputs != alternative;
    cfg.inputs = conditioned ? inputs_ : nullptr;
    cfg.weight_decay = !alternative ? o_.weight_decay : conditioned ? kAblationWeightDecay : 0.0;
    cfg.label_smoothing = alternative ? 0.0 : o_.label_smoothing;
    cfg.use_augmented = !alternative;
    cfg.held_out_decision_concepts = o_.held_out_decision_concepts && target == ConceptTarget::kVlmLabels &&
                                     !alternative && std::abs(lambda - main_lambda_) < 1e-12;
    ASSIGN_OR_RETURN(ConceptOutputs c, TrainConceptOutputs(d_, cfg));
    bar_->Advance(ConceptLayerUnits(o_, d_.num_train_frames()) *
                      (cfg.held_out_decision_concepts ? 1 + static_cast<int64_t>(d_.train.size()) : 1),
                  label_);
    return &cache_.emplace(key, std::move(c)).first->second;
  }

  // Fits trees at `depths` on one set of rows; returns them by depth. The rows are the layer's
  // decision concepts (held out for the main layer), or with `in_sample` its own reading of
  // the training frames.
  absl::StatusOr<std::map<int, TreeRun>> Trees(const ConceptOutputs& c, bool history, const std::vector<int>& depths,
                                              const std::string& what, bool in_sample = false) {
    const Eigen::MatrixXd* reading = in_sample ? &c.train_c : &c.decision_c;
    if (!in_sample && c.config.held_out_decision_concepts && o_.choose_decision_concepts) {
      ASSIGN_OR_RETURN(const bool held_out, ChooseHeldOut(c, history));
      if (!held_out) reading = &c.train_c;
    }
    ASSIGN_OR_RETURN(TreeRows rows, BuildTreeRows(d_, *reading, history));
    std::map<int, TreeRun> out;
    for (int depth : depths) {
      bar_->SetLabel(absl::StrCat(label_, ": ", what, " depth ", depth));
      ASSIGN_OR_RETURN(TreeRun t, FitAndEvaluateTree(d_, rows, c.test_c, depth, seed_));
      bar_->Advance(TreeUnits(rows.rows.num_rows(), rows.rows.num_features()), label_);
      out.emplace(depth, std::move(t));
    }
    return out;
  }

  // pipeline::ChooseDecisionConcepts at the main depth for the layer's two readings, once per
  // history setting; the choice is counted in held_out_chosen().
  absl::StatusOr<bool> ChooseHeldOut(const ConceptOutputs& c, bool history) {
    auto it = choices_.find(history);
    if (it != choices_.end()) return it->second;
    ASSIGN_OR_RETURN(std::vector<tree::Episode> in, ConceptEpisodes(d_, c.train_c));
    ASSIGN_OR_RETURN(std::vector<tree::Episode> out, ConceptEpisodes(d_, c.decision_c));
    tree::TreeOptions opt;
    opt.max_depth = o_.main_depth;
    opt.random_state = seed_;
    ASSIGN_OR_RETURN(pipeline::DecisionConceptsChoice ch,
                     pipeline::ChooseDecisionConcepts(in, out, d_.task->concepts, history, opt));
    choices_[history] = ch.held_out;
    return ch.held_out;
  }
  // Per history setting, whether the main trees train on held-out concepts (empty before).
  const std::map<bool, bool>& choices() const { return choices_; }

  absl::StatusOr<LinearRun> Linear(const Eigen::MatrixXd& train_x, const Eigen::MatrixXd& test_x, bool history,
                                   LinearConfig cfg, const std::string& what) {
    bar_->SetLabel(absl::StrCat(label_, ": ", what, history ? " (history)" : ""));
    cfg.seed = seed_;
    cfg.path_points = o_.linear_path_points;
    cfg.max_rows = o_.linear_max_rows;
    ASSIGN_OR_RETURN(LinearRun r, FitAndEvaluateLinear(d_, train_x, test_x, history, cfg));
    const int points = cfg.selection == LinearConfig::Selection::kFixedLambda ? 10 : o_.linear_path_points;
    bar_->Advance(PathUnits(r.train_rows, static_cast<int>(train_x.cols()) * (history ? 2 : 1), points), label_);
    return r;
  }

 private:
  const ExperimentOptions& o_;
  const TaskData& d_;
  const ConditionedInputs* inputs_;
  double main_lambda_;
  uint32_t seed_;
  ProgressBar* bar_;
  std::string label_;
  std::map<std::pair<int, double>, ConceptOutputs> cache_;
  std::map<bool, bool> choices_;
};


SeedStudy::SeedStudy(const ExperimentOptions& o, const TaskData& data, const ConditionedInputs* inputs, int seed,
                     ProgressBar* bar, ExperimentResults* part, ConceptAccuracyResult* acc)
    : o_(o),
      data_(data),
      task_(data.task->id),
      m_(data.task->num_concepts()),
      lam_(data.task->skill_loss_weight),
      md_(o.main_depth),
      s_(seed),
      seed_(static_cast<uint32_t>(seed)),
      bar_(bar),
      res_(part),
      acc_(acc),
      depths_(o.depths),
      runner_(std::make_unique<Runner>(o, data, inputs, lam_, seed_, bar,
                                       absl::StrCat(task_, " seed ", seed + 1, "/", o.seeds))),
      run_(*runner_) {
  if (!Contains(depths_, md_)) depths_.push_back(md_);
  std::sort(depths_.begin(), depths_.end());
  for (int d = o.lambda_depth_min; d <= o.lambda_depth_max; ++d) lambda_depths_.push_back(d);
}

SeedStudy::~SeedStudy() = default;

absl::Status SeedStudy::Run() {
  ASSIGN_OR_RETURN(const ConceptOutputs* main_c, run_.Concepts(ConceptTarget::kVlmLabels, lam_));
  ConceptAccuracy(*main_c);
  RETURN_IF_ERROR(MainTrees(*main_c));
  RETURN_IF_ERROR(OraclePerception());
  RETURN_IF_ERROR(LambdaSweep());
  RETURN_IF_ERROR(LayerAblations());
  return LinearHeads(*main_c);
}

MethodResult& SeedStudy::Method(const std::string& name, bool history) {
  return FindOrAdd(res_->methods, MethodResult{.task = task_, .method = name, .history = history});
}

SettingResult& SeedStudy::Setting(const std::string& name) {
  return FindOrAdd(res_->settings, SettingResult{.task = task_, .setting = name});
}

void SeedStudy::PutSetting(const std::string& name, const TreeRun& t) {
  SettingResult& r = Setting(name);
  Put(r.cr, s_, t.eval.cr);
  Put(r.used_concepts, s_, t.stats.used_concepts);
  Put(r.internal_nodes, s_, t.stats.internal_nodes);
  Put(r.leaves, s_, t.leaves);
  Put(r.path_length, s_, t.stats.mean_path_length);
}

void SeedStudy::ConceptAccuracy(const ConceptOutputs& main) {
  const ConceptOutputs* main_c = &main;
  for (int k = 0; k < m_; ++k) {
    double a = 0;
    for (const TestEpisode& ep : data_.test)
      for (const TestStep& st : ep.steps) a += (main_c->test_c(st.row, k) > 0.5) == (st.truth[k] == 1);
    Put(acc_->test_accuracy[k], s_, a / std::max(1, data_.num_test_steps()));
    double brier = 0;
    for (const TestEpisode& ep : data_.test)
      for (const TestStep& st : ep.steps) brier += std::pow(main_c->test_c(st.row, k) - st.truth[k], 2);
    Put(acc_->test_brier[k], s_, brier / std::max(1, data_.num_test_steps()));
    double b = 0;
    for (int i = 0; i < data_.num_train_frames(); ++i)
      b += (main_c->train_c(i, k) > 0.5) == (data_.train_labels(i, k) > 0.5);
    Put(acc_->train_label_accuracy[k], s_, b / std::max(1, data_.num_train_frames()));
  }
}

absl::Status SeedStudy::MainTrees(const ConceptOutputs& main) {
  const ConceptOutputs* main_c = &main;
  std::map<bool, std::map<int, TreeRun>> main_trees;
  for (bool history : {false, true}) {
    ASSIGN_OR_RETURN(main_trees[history],
                     run_.Trees(*main_c, history, depths_, history ? "ConceptTree (history)" : "ConceptTree"));
    for (auto& [depth, t] : main_trees[history]) {
      DepthPoint& p = FindOrAdd(res_->depth, DepthPoint{.task = task_, .history = history, .depth = depth});
      Put(p.cr, s_, t.eval.cr);
      Put(p.step_accuracy, s_, t.eval.step_accuracy);
      Put(p.used_concepts, s_, t.stats.used_concepts);
      Put(p.internal_nodes, s_, t.stats.internal_nodes);
      Put(p.leaves, s_, t.leaves);
      Put(p.path_length, s_, t.stats.mean_path_length);
    }
    const TreeRun& t = main_trees[history].at(md_);
    MethodResult& r = Method(kConceptTree, history);
    Put(r.cr, s_, t.eval.cr);
    Put(r.step_accuracy, s_, t.eval.step_accuracy);
    if (o_.held_out_decision_concepts) {
      const auto ch = run_.choices().find(history);
      Put(r.held_out_concepts, s_, ch == run_.choices().end() || ch->second ? 1.0 : 0.0);
    }
    PutSetting(history ? kSettingFull : kSettingNoHistory, t);

    InterpretabilityResult& ir = FindOrAdd(res_->interpretability, InterpretabilityResult{.task = task_, .history = history});
    Put(ir.tree_uc, s_, t.stats.used_concepts);
    Put(ir.tree_in, s_, t.stats.internal_nodes);
    Put(ir.tree_apl, s_, t.stats.mean_path_length);

    ImportanceResult& imp = FindOrAdd(res_->importance, ImportanceResult{.task = task_, .history = history, .tree_importance = std::vector<PerSeed>(m_), .linear_weight = std::vector<PerSeed>(m_)});
    for (int k = 0; k < m_; ++k) Put(imp.tree_importance[k], s_, t.importance[k]);

    ASSIGN_OR_RETURN(InterventionSummary iv, StudyInterventions(data_, t));
    InterventionResult& ivr = FindOrAdd(res_->interventions, InterventionResult{.task = task_, .history = history});
    ivr.errors += iv.errors;
    ivr.diagnosed += iv.diagnosed;
    ivr.fixed += iv.fixed;
    ivr.truth_agrees += iv.truth_agrees;
    ivr.single_edit += iv.single_edit;
    ivr.counterfactuals += iv.counterfactuals;
    ivr.counterfactual_edits += iv.counterfactual_edits;
    if (iv.errors > 0) ivr.fix_rate.push_back(static_cast<double>(iv.fixed) / iv.errors);
    for (auto& c : iv.cases) ivr.cases.emplace_back(s_, std::move(c));

    GatingResult& g = FindOrAdd(res_->gating, GatingResult{.task = task_, .history = history});
    size_t row = 0;
    for (const metrics::EpisodeResult& ep : t.eval.episodes) {
      for (size_t k = 0; k < ep.predicted.size(); ++k, ++row) {
        const tree::DecisionPath& path = t.paths[row];
        GatedDecision gd;
        gd.margin = path.steps.empty() ? std::numeric_limits<double>::infinity() : path.min_margin;
        for (const tree::PathStep& st : path.steps) gd.confidence = std::min(gd.confidence, std::max(st.value, 1 - st.value));
        gd.wrong = ep.predicted[k] != ep.expected[k];
        g.decisions.push_back(gd);
      }
    }

    if (history) PathConceptStats(data_, t, s_, acc_);
    if (s_ == 0 && history) res_->trees[task_] = t.model;
  }
  return absl::OkStatus();
}

absl::Status SeedStudy::OraclePerception() {
  const Eigen::MatrixXd truth = data_.TestTruth();
  for (bool history : {false, true}) {
    ASSIGN_OR_RETURN(TreeRows rows, BuildTreeRows(data_, data_.train_labels, history));
    ASSIGN_OR_RETURN(TreeRun t, FitAndEvaluateTree(data_, rows, truth, md_, seed_));
    bar_->Advance(TreeUnits(rows.rows.num_rows(), rows.rows.num_features()),
                absl::StrCat(task_, " seed_ ", s_ + 1, "/", o_.seeds));
    MethodResult& r = FindOrAdd(res_->oracle, MethodResult{.task = task_, .method = "oracle perception", .history = history});
    Put(r.cr, s_, t.eval.cr);
    Put(r.step_accuracy, s_, t.eval.step_accuracy);
  }
  return absl::OkStatus();
}

absl::Status SeedStudy::LambdaSweep() {
  // "w/o_ skill loss" ablation.
  bool no_skill_done = false;
  for (double l : o_.lambdas) {
    // Every λ alike: trees on the layer's_ in-sample concepts (held-out ones would cost a
    // layer per training episode for each λ); the main λ's_ in-sample row is
    // kSettingInSampleConcepts.
    ASSIGN_OR_RETURN(const ConceptOutputs* c, run_.Concepts(ConceptTarget::kVlmLabels, l));
    std::vector<int> ds = lambda_depths_;
    if (l == 0.0 && !Contains(ds, md_)) ds.push_back(md_);
    if (std::abs(l - lam_) < 1e-12 && !Contains(ds, md_)) ds.push_back(md_);
    using TreesByDepth = std::map<int, TreeRun>;
    ASSIGN_OR_RETURN(TreesByDepth sweep, run_.Trees(*c, true, ds, absl::StrCat("lambda ", l), true));
    const std::map<int, TreeRun>* trees = &sweep;
    if (std::abs(l - lam_) < 1e-12) PutSetting(kSettingInSampleConcepts, trees->at(md_));
    for (int dd : lambda_depths_) {
      LambdaPoint& p = FindOrAdd(res_->lambda, LambdaPoint{.task = task_, .lambda = l, .depth = dd});
      Put(p.cr, s_, trees->at(dd).eval.cr);
    }
    if (l == 0.0) {
      PutSetting(kSettingNoSkillLoss, trees->at(md_));
      no_skill_done = true;
    }
  }
  if (!no_skill_done) {
    ASSIGN_OR_RETURN(const ConceptOutputs* c0, run_.Concepts(ConceptTarget::kVlmLabels, 0.0));
    ASSIGN_OR_RETURN(auto t0, run_.Trees(*c0, true, {md_}, "w/o_ skill loss", true));
    PutSetting(kSettingNoSkillLoss, t0.at(md_));
  }
  return absl::OkStatus();
}

absl::Status SeedStudy::LayerAblations() {
  {
  ASSIGN_OR_RETURN(const ConceptOutputs* cr, run_.Concepts(ConceptTarget::kVlmLabels, lam_, /*alternative=*/true));
  ASSIGN_OR_RETURN(auto tr, run_.Trees(*cr, true, {md_}, "other concept layer", true));
  PutSetting(o_.condition_inputs ? kSettingRawLayer : kSettingConditionedLayer, tr.at(md_));
  }
  ASSIGN_OR_RETURN(const ConceptOutputs* cs, run_.Concepts(ConceptTarget::kSimilarity, lam_));
  ASSIGN_OR_RETURN(auto ts, run_.Trees(*cs, true, {md_}, "similarity target", true));
  PutSetting(kSettingSimilarity, ts.at(md_));
  return absl::OkStatus();
}

absl::Status SeedStudy::LinearHeads(const ConceptOutputs& main) {
  const ConceptOutputs* main_c = &main;
  ASSIGN_OR_RETURN(const ConceptOutputs* vlg_c, run_.Concepts(ConceptTarget::kVlmLabels, 0.0));
  ASSIGN_OR_RETURN(const ConceptOutputs* lf_c, run_.Concepts(ConceptTarget::kSimilarity, 0.0));
  for (bool history : {false, true}) {
    LinearConfig slc;
    slc.selection = LinearConfig::Selection::kWongTolerance;
    slc.batch_size = 256;
    ASSIGN_OR_RETURN(LinearRun a, run_.Linear(main_c->decision_c, main_c->test_c, history, slc, kConceptSlc));
    LinearConfig vlg;
    vlg.selection = LinearConfig::Selection::kConceptsPerClass;
    vlg.max_concepts_per_class = 5;
    vlg.batch_size = 512;
    ASSIGN_OR_RETURN(LinearRun b, run_.Linear(vlg_c->train_u, vlg_c->test_u, history, vlg, kVlgCbm));
    LinearConfig lf;
    lf.selection = LinearConfig::Selection::kFixedLambda;
    lf.lambda = 7e-4;
    lf.batch_size = 256;
    ASSIGN_OR_RETURN(LinearRun c, run_.Linear(lf_c->train_u, lf_c->test_u, history, lf, kLabelFreeCbm));
    for (auto [name, lr] : {std::pair<const char*, const LinearRun*>{kConceptSlc, &a}, {kVlgCbm, &b},
                            {kLabelFreeCbm, &c}}) {
      MethodResult& r = Method(name, history);
      Put(r.cr, s_, lr->eval.cr);
      Put(r.step_accuracy, s_, lr->eval.step_accuracy);
      Put(r.lambda, s_, lr->lambda);
      Put(r.nonzero_weights, s_, lr->stats.nonzero_weights);
    }
    for (InterpretabilityResult& ir : res_->interpretability)
      if (ir.task == task_ && ir.history == history) {
        Put(ir.linear_uc, s_, a.stats.used_concepts);
        Put(ir.linear_nzw, s_, a.stats.nonzero_weights);
        Put(ir.linear_cps, s_, a.stats.concepts_per_class);
      }
    for (ImportanceResult& imp : res_->importance)
      if (imp.task == task_ && imp.history == history)
        for (int k = 0; k < m_; ++k) Put(imp.linear_weight[k], s_, a.concept_weight[k]);
  }
  return absl::OkStatus();
}

}  // namespace concepttree::experiment::internal
