#include "common/experiment/experiment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <atomic>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/encoder/encoder.h"
#include "common/experiment/progress.h"
#include "common/experiment/seed_results.h"
#include "common/pipeline/concept_tree.h"
#include "common/sim/task.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

using internal::FileSeed;
using internal::FileSeedAccuracy;
using internal::FindOrAdd;
using internal::PathConceptStats;
using internal::Put;

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Work estimates for the progress bar, in units of roughly 10 ms on one core.
int64_t ConceptLayerUnits(const ExperimentOptions& o, int frames) {
  return std::max<int64_t>(1, static_cast<int64_t>(o.concept_steps) * std::min(frames, 512) / 1500);
}
int64_t TreeUnits(int64_t rows, int features) { return std::max<int64_t>(1, rows * features / 20000); }
int64_t PathUnits(int64_t rows, int features, int points) {
  return 20 + rows * features * points / 10000 / 10;
}

int64_t HistoryRowsEstimate(const sim::TaskSpec& t, const ExperimentOptions& o, int fpw) {
  return static_cast<int64_t>(o.data.train_episodes) * t.num_steps() * fpw * fpw;
}

// How many tree fits and concept layers one seed of one task needs (for the progress bar).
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

bool Contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

// Everything one seed of one task produces, before it is filed into the results.
class SeedRunner {
 public:
  // `main_lambda`: the task's λ; its VLM-label layer is the main ConceptTree's, the one whose
  // decision modules train on held-out concepts (ExperimentOptions::held_out_decision_concepts).
  SeedRunner(const ExperimentOptions& o, const TaskData& d, const ConditionedInputs* inputs, double main_lambda,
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

}  // namespace

const std::vector<std::string>& MethodNames() {
  static const std::vector<std::string> m = {kLabelFreeCbm, kVlgCbm, kConceptSlc, kConceptTree};
  return m;
}

ExperimentOptions ExperimentOptions::Full(std::vector<std::string> tasks) {
  ExperimentOptions o;
  o.tasks = std::move(tasks);
  return o;
}

ExperimentOptions ExperimentOptions::Quick(const std::string& task) {
  ExperimentOptions o;
  o.tasks = {task};
  o.seeds = 2;
  o.quick = true;
  o.preset = "quick";
  o.data.frame_stride = 5;
  o.linear_path_points = 50;
  return o;
}

ExperimentOptions ExperimentOptions::Tiny(const std::string& task) {
  ExperimentOptions o = Quick(task);
  o.preset = "tiny";
  o.data.train_episodes = 3;
  o.data.test_episodes = 4;
  o.data.frame_stride = 10;
  o.concept_steps = 300;
  o.lambda_depth_max = 6;
  o.linear_path_points = 12;
  return o;
}

absl::StatusOr<ExperimentResults> RunExperiment(const ExperimentOptions& options) {
  ExperimentOptions o = options;
  if (o.weight_decay < 0) o.weight_decay = pipeline::DefaultWeightDecay(o.encoder.kind);
  const auto t_start = Clock::now();
  if (o.tasks.empty()) return absl::InvalidArgumentError("no tasks");
  if (o.seeds <= 0) return absl::InvalidArgumentError(absl::StrCat("--seeds must be positive, got ", o.seeds));
  if (o.concept_steps <= 0) return absl::InvalidArgumentError("concept-layer steps must be positive");
  std::vector<const sim::TaskSpec*> specs;
  for (const std::string& t : o.tasks) {
    ASSIGN_OR_RETURN(const sim::TaskSpec* s, sim::FindTask(t));
    specs.push_back(s);
  }
  ASSIGN_OR_RETURN(std::unique_ptr<encoder::Encoder> enc, encoder::CreateEncoder(o.encoder));

  ExperimentResults res;
  res.options = o;
  res.encoder_id = enc->id();
  res.encoder_version = enc->version();

  int64_t total = 0;
  for (const sim::TaskSpec* s : specs) total += FramesToEncode(*s, o.data) + o.seeds * SeedUnits(*s, o);
  ProgressBar bar(total, o.progress);

  std::vector<int> lambda_depths;
  for (int dd = o.lambda_depth_min; dd <= o.lambda_depth_max; ++dd) lambda_depths.push_back(dd);

  for (const sim::TaskSpec* spec : specs) {
    const std::string task = spec->id;
    const int m = spec->num_concepts();
    DataOptions dopt = o.data;
    int last_frames = 0;
    dopt.on_frames = [&](int done, int all) {
      bar.Advance(done - last_frames, absl::StrCat(task, ": rendering + encoding frames ", done, "/", all));
      last_frames = done;
    };
    ASSIGN_OR_RETURN(TaskData data, CollectTaskData(*spec, *enc, dopt));
    const auto t_methods = Clock::now();
    // Fitted for the main layer or for the ablation's conditioned layer.
    bar.SetLabel(absl::StrCat(task, ": conditioning the concept layer's input"));
    ASSIGN_OR_RETURN(const ConditionedInputs inputs, ConditionInputs(data, o.input));

    TaskInfo info;
    info.id = task;
    info.name = spec->name;
    info.num_concepts = m;
    info.num_skills = static_cast<int>(data.classes.size());
    info.num_steps = spec->num_steps();
    info.lambda = spec->skill_loss_weight;
    info.train_episodes = static_cast<int>(data.train.size());
    info.train_frames = data.num_train_frames();
    info.frames_per_window = data.frames_per_window;
    info.test_episodes = static_cast<int>(data.test.size());
    info.test_steps = data.num_test_steps();
    info.data_seconds = data.wall_seconds;
    info.render_seconds = data.render_seconds;
    info.encode_seconds = data.encode_seconds;
    info.window_drift = data.window_drift;
    info.feature_cache_hits = data.cache_hits;
    info.feature_cache_misses = data.cache_misses;
    info.label_error = data.label_error;
    info.concept_input_dim = o.condition_inputs ? inputs.transform.output_dim() : data.feature_dim;
    info.concepts = spec->concepts;
    info.classes = data.classes;

    const double lam = spec->skill_loss_weight;
    const int md = o.main_depth;
    std::vector<int> depths = o.depths;
    if (!Contains(depths, md)) depths.push_back(md);
    std::sort(depths.begin(), depths.end());

    ConceptAccuracyResult acc;
    acc.task = task;
    acc.test_accuracy.assign(m, {});
    acc.train_label_accuracy.assign(m, {});
    acc.test_brier.assign(m, {});
    acc.path_uses.assign(m, 0);
    acc.path_wrong.assign(m, 0);
    acc.test_true_fraction.assign(m, 0.0);
    for (const TestEpisode& ep : data.test)
      for (const TestStep& st : ep.steps)
        for (int k = 0; k < m; ++k) acc.test_true_fraction[k] += st.truth[k];
    for (int k = 0; k < m; ++k) acc.test_true_fraction[k] /= std::max(1, data.num_test_steps());

    // Seeds are independent: they run on o.seed_threads workers, each into its own part of
    // the results, and the parts are filed in seed order (the same results as one thread).
    std::vector<ExperimentResults> parts(o.seeds);
    std::vector<ConceptAccuracyResult> acc_parts(o.seeds, acc);
    auto run_seed = [&](const int s) -> absl::Status {
      ExperimentResults& res = parts[s];
      ConceptAccuracyResult& acc = acc_parts[s];
      const uint32_t seed = static_cast<uint32_t>(s);
      SeedRunner run(o, data, &inputs, lam, seed, &bar,
                     absl::StrCat(task, " seed ", s + 1, "/", o.seeds));
      auto method = [&](const std::string& name, bool history) -> MethodResult& {
        return FindOrAdd(
            res.methods,
            [&](const MethodResult& r) { return r.task == task && r.method == name && r.history == history; },
            [&] {
              MethodResult r;
              r.task = task;
              r.method = name;
              r.history = history;
              return r;
            });
      };
      auto setting = [&](const std::string& name) -> SettingResult& {
        return FindOrAdd(
            res.settings, [&](const SettingResult& r) { return r.task == task && r.setting == name; },
            [&] {
              SettingResult r;
              r.task = task;
              r.setting = name;
              return r;
            });
      };
      auto put_setting = [&](const std::string& name, const TreeRun& t) {
        SettingResult& r = setting(name);
        Put(r.cr, s, t.eval.cr);
        Put(r.used_concepts, s, t.stats.used_concepts);
        Put(r.internal_nodes, s, t.stats.internal_nodes);
        Put(r.leaves, s, t.leaves);
        Put(r.path_length, s, t.stats.mean_path_length);
      };

      // ---- ConceptTree with the task's λ: main results, depth ablation, interventions.
      ASSIGN_OR_RETURN(const ConceptOutputs* main_c, run.Concepts(ConceptTarget::kVlmLabels, lam));
      for (int k = 0; k < m; ++k) {
        double a = 0;
        for (const TestEpisode& ep : data.test)
          for (const TestStep& st : ep.steps) a += (main_c->test_c(st.row, k) > 0.5) == (st.truth[k] == 1);
        Put(acc.test_accuracy[k], s, a / std::max(1, data.num_test_steps()));
        double brier = 0;
        for (const TestEpisode& ep : data.test)
          for (const TestStep& st : ep.steps) brier += std::pow(main_c->test_c(st.row, k) - st.truth[k], 2);
        Put(acc.test_brier[k], s, brier / std::max(1, data.num_test_steps()));
        double b = 0;
        for (int i = 0; i < data.num_train_frames(); ++i)
          b += (main_c->train_c(i, k) > 0.5) == (data.train_labels(i, k) > 0.5);
        Put(acc.train_label_accuracy[k], s, b / std::max(1, data.num_train_frames()));
      }
      std::map<bool, std::map<int, TreeRun>> main_trees;
      for (bool history : {false, true}) {
        ASSIGN_OR_RETURN(main_trees[history],
                         run.Trees(*main_c, history, depths, history ? "ConceptTree (history)" : "ConceptTree"));
        for (auto& [depth, t] : main_trees[history]) {
          DepthPoint& p = FindOrAdd(
              res.depth,
              [&](const DepthPoint& x) { return x.task == task && x.history == history && x.depth == depth; },
              [&] {
                DepthPoint x;
                x.task = task;
                x.history = history;
                x.depth = depth;
                return x;
              });
          Put(p.cr, s, t.eval.cr);
          Put(p.step_accuracy, s, t.eval.step_accuracy);
          Put(p.used_concepts, s, t.stats.used_concepts);
          Put(p.internal_nodes, s, t.stats.internal_nodes);
          Put(p.leaves, s, t.leaves);
          Put(p.path_length, s, t.stats.mean_path_length);
        }
        const TreeRun& t = main_trees[history].at(md);
        MethodResult& r = method(kConceptTree, history);
        Put(r.cr, s, t.eval.cr);
        Put(r.step_accuracy, s, t.eval.step_accuracy);
        if (o.held_out_decision_concepts) {
          const auto ch = run.choices().find(history);
          Put(r.held_out_concepts, s, ch == run.choices().end() || ch->second ? 1.0 : 0.0);
        }
        put_setting(history ? kSettingFull : kSettingNoHistory, t);

        InterpretabilityResult& ir = FindOrAdd(
            res.interpretability,
            [&](const InterpretabilityResult& x) { return x.task == task && x.history == history; },
            [&] {
              InterpretabilityResult x;
              x.task = task;
              x.history = history;
              return x;
            });
        Put(ir.tree_uc, s, t.stats.used_concepts);
        Put(ir.tree_in, s, t.stats.internal_nodes);
        Put(ir.tree_apl, s, t.stats.mean_path_length);

        ImportanceResult& imp = FindOrAdd(
            res.importance, [&](const ImportanceResult& x) { return x.task == task && x.history == history; },
            [&] {
              ImportanceResult x;
              x.task = task;
              x.history = history;
              x.tree_importance.assign(m, {});
              x.linear_weight.assign(m, {});
              return x;
            });
        for (int k = 0; k < m; ++k) Put(imp.tree_importance[k], s, t.importance[k]);

        ASSIGN_OR_RETURN(InterventionSummary iv, StudyInterventions(data, t));
        InterventionResult& ivr = FindOrAdd(
            res.interventions, [&](const InterventionResult& x) { return x.task == task && x.history == history; },
            [&] {
              InterventionResult x;
              x.task = task;
              x.history = history;
              return x;
            });
        ivr.errors += iv.errors;
        ivr.diagnosed += iv.diagnosed;
        ivr.fixed += iv.fixed;
        ivr.truth_agrees += iv.truth_agrees;
        if (iv.errors > 0) ivr.fix_rate.push_back(static_cast<double>(iv.fixed) / iv.errors);
        for (auto& c : iv.cases) ivr.cases.emplace_back(s, std::move(c));

        if (history) PathConceptStats(data, t, s, &acc);
        if (s == 0 && history) res.trees[task] = t.model;
      }

      // ---- Diagnostic: perfect perception (tree on the VLM labels, ground truth at test).
      {
        const Eigen::MatrixXd truth = data.TestTruth();
        for (bool history : {false, true}) {
          ASSIGN_OR_RETURN(TreeRows rows, BuildTreeRows(data, data.train_labels, history));
          ASSIGN_OR_RETURN(TreeRun t, FitAndEvaluateTree(data, rows, truth, md, seed));
          bar.Advance(TreeUnits(rows.rows.num_rows(), rows.rows.num_features()),
                      absl::StrCat(task, " seed ", s + 1, "/", o.seeds));
          MethodResult& r = FindOrAdd(
              res.oracle, [&](const MethodResult& x) { return x.task == task && x.history == history; },
              [&] {
                MethodResult x;
                x.task = task;
                x.method = "oracle perception";
                x.history = history;
                return x;
              });
          Put(r.cr, s, t.eval.cr);
          Put(r.step_accuracy, s, t.eval.step_accuracy);
        }
      }

      // ---- λ sweep (with history) over depths lambda_depth_min..max; λ = 0 is also the
      // "w/o skill loss" ablation.
      bool no_skill_done = false;
      for (double l : o.lambdas) {
        // Every λ alike: trees on the layer's in-sample concepts (held-out ones would cost a
        // layer per training episode for each λ); the main λ's in-sample row is
        // kSettingInSampleConcepts.
        ASSIGN_OR_RETURN(const ConceptOutputs* c, run.Concepts(ConceptTarget::kVlmLabels, l));
        std::vector<int> ds = lambda_depths;
        if (l == 0.0 && !Contains(ds, md)) ds.push_back(md);
        if (std::abs(l - lam) < 1e-12 && !Contains(ds, md)) ds.push_back(md);
        using TreesByDepth = std::map<int, TreeRun>;
        ASSIGN_OR_RETURN(TreesByDepth sweep, run.Trees(*c, true, ds, absl::StrCat("lambda ", l), true));
        const std::map<int, TreeRun>* trees = &sweep;
        if (std::abs(l - lam) < 1e-12) put_setting(kSettingInSampleConcepts, trees->at(md));
        for (int dd : lambda_depths) {
          LambdaPoint& p = FindOrAdd(
              res.lambda, [&](const LambdaPoint& x) { return x.task == task && x.lambda == l && x.depth == dd; },
              [&] {
                LambdaPoint x;
                x.task = task;
                x.lambda = l;
                x.depth = dd;
                return x;
              });
          Put(p.cr, s, trees->at(dd).eval.cr);
        }
        if (l == 0.0) {
          put_setting(kSettingNoSkillLoss, trees->at(md));
          no_skill_done = true;
        }
      }
      if (!no_skill_done) {
        ASSIGN_OR_RETURN(const ConceptOutputs* c0, run.Concepts(ConceptTarget::kVlmLabels, 0.0));
        ASSIGN_OR_RETURN(auto t0, run.Trees(*c0, true, {md}, "w/o skill loss", true));
        put_setting(kSettingNoSkillLoss, t0.at(md));
      }

      // ---- The other concept-layer recipe (conditioned vs the paper's raw layer), with history.
      {
        ASSIGN_OR_RETURN(const ConceptOutputs* cr, run.Concepts(ConceptTarget::kVlmLabels, lam, /*alternative=*/true));
        ASSIGN_OR_RETURN(auto tr, run.Trees(*cr, true, {md}, "other concept layer", true));
        put_setting(o.condition_inputs ? kSettingRawLayer : kSettingConditionedLayer, tr.at(md));
      }

      // ---- Similarity-target ablation (ConceptTree with the concept layer on similarity targets).
      {
        ASSIGN_OR_RETURN(const ConceptOutputs* cs, run.Concepts(ConceptTarget::kSimilarity, lam));
        ASSIGN_OR_RETURN(auto ts, run.Trees(*cs, true, {md}, "similarity target", true));
        put_setting(kSettingSimilarity, ts.at(md));
      }

      // ---- Linear heads.
      ASSIGN_OR_RETURN(const ConceptOutputs* vlg_c, run.Concepts(ConceptTarget::kVlmLabels, 0.0));
      ASSIGN_OR_RETURN(const ConceptOutputs* lf_c, run.Concepts(ConceptTarget::kSimilarity, 0.0));
      for (bool history : {false, true}) {
        LinearConfig slc;
        slc.selection = LinearConfig::Selection::kWongTolerance;
        slc.batch_size = 256;
        ASSIGN_OR_RETURN(LinearRun a, run.Linear(main_c->decision_c, main_c->test_c, history, slc, kConceptSlc));
        LinearConfig vlg;
        vlg.selection = LinearConfig::Selection::kConceptsPerClass;
        vlg.max_concepts_per_class = 5;
        vlg.batch_size = 512;
        ASSIGN_OR_RETURN(LinearRun b, run.Linear(vlg_c->train_u, vlg_c->test_u, history, vlg, kVlgCbm));
        LinearConfig lf;
        lf.selection = LinearConfig::Selection::kFixedLambda;
        lf.lambda = 7e-4;
        lf.batch_size = 256;
        ASSIGN_OR_RETURN(LinearRun c, run.Linear(lf_c->train_u, lf_c->test_u, history, lf, kLabelFreeCbm));
        for (auto [name, lr] : {std::pair<const char*, const LinearRun*>{kConceptSlc, &a}, {kVlgCbm, &b},
                                {kLabelFreeCbm, &c}}) {
          MethodResult& r = method(name, history);
          Put(r.cr, s, lr->eval.cr);
          Put(r.step_accuracy, s, lr->eval.step_accuracy);
          Put(r.lambda, s, lr->lambda);
          Put(r.nonzero_weights, s, lr->stats.nonzero_weights);
        }
        for (InterpretabilityResult& ir : res.interpretability)
          if (ir.task == task && ir.history == history) {
            Put(ir.linear_uc, s, a.stats.used_concepts);
            Put(ir.linear_nzw, s, a.stats.nonzero_weights);
            Put(ir.linear_cps, s, a.stats.concepts_per_class);
          }
        for (ImportanceResult& imp : res.importance)
          if (imp.task == task && imp.history == history)
            for (int k = 0; k < m; ++k) Put(imp.linear_weight[k], s, a.concept_weight[k]);
      }
      return absl::OkStatus();
    };
    std::vector<absl::Status> seed_status(o.seeds);
    {
      std::atomic<int> next{0};
      auto worker = [&] {
        for (int s = next++; s < o.seeds; s = next++) seed_status[s] = run_seed(s);
      };
      const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      const int workers = std::clamp(o.seed_threads > 0 ? o.seed_threads : hw, 1, o.seeds);
      std::vector<std::thread> pool;
      for (int w = 1; w < workers; ++w) pool.emplace_back(worker);
      worker();
      for (auto& t : pool) t.join();
    }
    for (int s = 0; s < o.seeds; ++s) {
      RETURN_IF_ERROR(seed_status[s]);
      FileSeed(parts[s], s, &res);
      FileSeedAccuracy(acc_parts[s], s, &acc);
    }
    res.concept_accuracy.push_back(std::move(acc));
    info.method_seconds = Since(t_methods);
    res.tasks.push_back(std::move(info));
  }
  res.wall_seconds = Since(t_start);
  bar.Finish(absl::StrCat("done in ", ProgressBar::FormatDuration(res.wall_seconds)));
  return res;
}

}  // namespace concepttree::experiment
