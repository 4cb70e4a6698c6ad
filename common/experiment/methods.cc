#include "common/experiment/methods.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/concept/held_out.h"
#include "common/concept/trainer.h"
#include "common/tree/counterfactual.h"
#include "common/tree/diagnosis.h"
#include "common/tree/history.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::vector<double> RowVector(const Eigen::MatrixXd& x, int row) {
  std::vector<double> v(static_cast<size_t>(x.cols()));
  for (int j = 0; j < x.cols(); ++j) v[j] = x(row, j);
  return v;
}

// Training episode indices except `skip` (-1: none).
std::vector<int> EpisodesExcept(const TaskData& data, int skip) {
  std::vector<int> e;
  for (int i = 0; i < static_cast<int>(data.train.size()); ++i)
    if (i != skip) e.push_back(i);
  return e;
}

}  // namespace

std::string ConceptTargetName(ConceptTarget t) { return t == ConceptTarget::kVlmLabels ? "vlm" : "similarity"; }

std::string SelectionName(LinearConfig::Selection s) {
  switch (s) {
    case LinearConfig::Selection::kWongTolerance: return "wong_tolerance";
    case LinearConfig::Selection::kConceptsPerClass: return "concepts_per_class";
    case LinearConfig::Selection::kFixedLambda: return "fixed_lambda";
  }
  return "?";
}

Eigen::MatrixXd SimilarityTargets(const Eigen::MatrixXd& s) {
  Eigen::MatrixXd t(s.rows(), s.cols());
  const double n = static_cast<double>(s.rows());
  for (int k = 0; k < s.cols(); ++k) {
    const double mean = s.col(k).mean();
    const double var = n > 1 ? (s.col(k).array() - mean).square().sum() / (n - 1) : 0.0;
    const double sd = std::sqrt(var);
    for (int i = 0; i < s.rows(); ++i)
      t(i, k) = sd > 1e-12 ? 1.0 / (1.0 + std::exp(-(s(i, k) - mean) / sd)) : 0.5;
  }
  return t;
}

absl::StatusOr<ConditionedInputs> ConditionInputs(const TaskData& data,
                                                  const concept_layer::FeatureTransformOptions& options) {
  ConditionedInputs c;
  ASSIGN_OR_RETURN(c.transform, concept_layer::FitFeatureTransform(data.train_features, options));
  c.train = c.transform.Apply(data.train_features);
  if (data.train_aug_features.rows() > 0) c.aug = c.transform.Apply(data.train_aug_features);
  return c;
}

namespace {

// The training rows of one concept layer: features, targets and skills (augmented copies
// beside the frames they copy), restricted to the frames of `episodes` (empty: all).
struct LayerRows {
  Eigen::MatrixXd h, y;
  std::vector<int> skills;
};

LayerRows SelectLayerRows(const TaskData& data, const ConceptLayerConfig& cfg, const Eigen::MatrixXd& y_all,
                          const std::vector<bool>& keep_frame) {
  const Eigen::MatrixXd& h_train = cfg.inputs ? cfg.inputs->train : data.train_features;
  const Eigen::MatrixXd& h_aug = cfg.inputs ? cfg.inputs->aug : data.train_aug_features;
  const Eigen::Index n_aug = cfg.use_augmented ? static_cast<Eigen::Index>(data.train_aug_source.size()) : 0;
  std::vector<std::pair<bool, Eigen::Index>> picked;  // (augmented, row)
  for (Eigen::Index i = 0; i < h_train.rows(); ++i)
    if (keep_frame[i]) picked.push_back({false, i});
  for (Eigen::Index i = 0; i < n_aug; ++i)
    if (keep_frame[data.train_aug_source[i]]) picked.push_back({true, i});
  LayerRows r;
  r.h.resize(static_cast<Eigen::Index>(picked.size()), h_train.cols());
  r.y.resize(r.h.rows(), y_all.cols());
  for (size_t k = 0; k < picked.size(); ++k) {
    const auto [aug, i] = picked[k];
    const Eigen::Index src = aug ? data.train_aug_source[i] : i;
    r.h.row(k) = aug ? h_aug.row(i) : h_train.row(i);
    r.y.row(k) = y_all.row(src);
    r.skills.push_back(data.train_class[src]);
  }
  return r;
}

absl::StatusOr<concept_layer::TrainResult> TrainLayer(const TaskData& data, const ConceptLayerConfig& cfg,
                                                      const LayerRows& rows) {
  concept_layer::TrainOptions co;
  co.lambda = cfg.lambda;
  co.steps = cfg.steps;
  co.seed = cfg.seed;
  co.num_skills = static_cast<int>(data.classes.size());
  co.progress_every = std::max(1, cfg.steps);
  co.weight_decay = cfg.weight_decay;
  co.label_smoothing = cfg.label_smoothing;
  ASSIGN_OR_RETURN(concept_layer::TrainResult r, concept_layer::Train(rows.h, rows.y, rows.skills, co));
  if (cfg.inputs) r.layer = cfg.inputs->transform.FoldIntoLayer(r.layer);
  return r;
}

Eigen::MatrixXd Sigmoid(const Eigen::MatrixXd& u) { return (1.0 / (1.0 + (-u.array()).exp())).matrix(); }

// decision_c: every training episode's frames read by a layer trained on the other episodes.
absl::StatusOr<Eigen::MatrixXd> HeldOutConcepts(const TaskData& data, const ConceptLayerConfig& cfg,
                                                const Eigen::MatrixXd& y) {
  std::vector<int> episode_of_row(static_cast<size_t>(data.num_train_frames()), -1);
  for (size_t e = 0; e < data.train.size(); ++e)
    for (const WindowRef& w : data.train[e].windows)
      for (int i = 0; i < w.rows; ++i) episode_of_row[w.row_begin + i] = static_cast<int>(e);
  auto train_without = [&](const std::vector<bool>& keep) -> absl::StatusOr<concept_layer::ConceptLayer> {
    ASSIGN_OR_RETURN(concept_layer::TrainResult r, TrainLayer(data, cfg, SelectLayerRows(data, cfg, y, keep)));
    return std::move(r.layer);
  };
  return concept_layer::HeldOutConcepts(data.train_features, episode_of_row, train_without);
}

}  // namespace

absl::StatusOr<ConceptOutputs> TrainConceptOutputs(const TaskData& data, const ConceptLayerConfig& cfg) {
  const auto t0 = Clock::now();
  ConceptOutputs out;
  out.config = cfg;
  const Eigen::MatrixXd y =
      cfg.target == ConceptTarget::kVlmLabels ? data.train_labels : SimilarityTargets(data.train_similarity);
  const std::vector<bool> all(static_cast<size_t>(data.num_train_frames()), true);
  ASSIGN_OR_RETURN(concept_layer::TrainResult r, TrainLayer(data, cfg, SelectLayerRows(data, cfg, y, all)));
  out.layer = std::move(r.layer);
  out.train_bce = r.final_full.bce;
  out.train_ce = r.final_full.ce;
  ASSIGN_OR_RETURN(out.train_u, out.layer.Logits(data.train_features));
  ASSIGN_OR_RETURN(out.test_u, out.layer.Logits(data.test_features));
  out.train_c = Sigmoid(out.train_u);
  out.test_c = Sigmoid(out.test_u);
  if (cfg.held_out_decision_concepts) {
    ASSIGN_OR_RETURN(out.decision_c, HeldOutConcepts(data, cfg, y));
  } else {
    out.decision_c = out.train_c;
  }
  out.seconds = Since(t0);
  return out;
}

absl::StatusOr<Evaluation> Evaluate(const TaskData& data, const std::vector<int>& predicted) {
  if (static_cast<int>(predicted.size()) != data.num_test_steps())
    return absl::InvalidArgumentError(
        absl::StrCat(predicted.size(), " predictions for ", data.num_test_steps(), " test steps"));
  Evaluation ev;
  for (const TestEpisode& ep : data.test) {
    metrics::EpisodeResult r;
    for (const TestStep& st : ep.steps) {
      r.predicted.push_back(predicted[st.row]);
      r.expected.push_back(st.expected_class);
    }
    ev.episodes.push_back(std::move(r));
  }
  ASSIGN_OR_RETURN(ev.cr, metrics::MeanCompletionRate(ev.episodes));
  ASSIGN_OR_RETURN(ev.step_accuracy, metrics::PooledStepAccuracy(ev.episodes));
  return ev;
}

Eigen::MatrixXd TestInputs(const TaskData& data, const Eigen::MatrixXd& x, bool history) {
  if (!history) return x;
  const int m = static_cast<int>(x.cols());
  Eigen::MatrixXd in(x.rows(), 2 * m);
  for (const TestEpisode& ep : data.test)
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      const int row = ep.steps[k].row;
      const int prev = k == 0 ? row : ep.steps[k - 1].row;
      in.row(row).head(m) = x.row(prev);
      in.row(row).tail(m) = x.row(row);
    }
  return in;
}

absl::StatusOr<std::vector<tree::Episode>> ConceptEpisodes(const TaskData& data, const Eigen::MatrixXd& c) {
  if (c.rows() != data.num_train_frames() || c.cols() != data.num_concepts())
    return absl::InvalidArgumentError(absl::StrCat("concepts are ", c.rows(), " x ", c.cols(), ", expected ",
                                                   data.num_train_frames(), " x ", data.num_concepts()));
  std::vector<tree::Episode> eps;
  for (const TrainEpisodeRef& ep : data.train) {
    tree::Episode e;
    for (const WindowRef& w : ep.windows) {
      tree::SkillWindow sw;
      sw.skill = w.skill;
      for (int i = 0; i < w.rows; ++i) sw.frames.push_back(RowVector(c, w.row_begin + i));
      e.push_back(std::move(sw));
    }
    eps.push_back(std::move(e));
  }
  return eps;
}

absl::StatusOr<TreeRows> BuildTreeRows(const TaskData& data, const Eigen::MatrixXd& c, bool history) {
  ASSIGN_OR_RETURN(std::vector<tree::Episode> eps, ConceptEpisodes(data, c));
  TreeRows r;
  r.history = history;
  const std::vector<std::string>& names = data.task->concepts;
  ASSIGN_OR_RETURN(r.rows, history ? tree::BuildHistoryRows(eps, names) : tree::BuildFrameRows(eps, names));
  return r;
}

absl::StatusOr<TreeRun> FitAndEvaluateTree(const TaskData& data, const TreeRows& rows, const Eigen::MatrixXd& test_c,
                                           int max_depth, uint32_t seed) {
  const auto t0 = Clock::now();
  TreeRun run;
  run.history = rows.history;
  run.depth = max_depth;
  tree::TreeOptions opt;  // entropy, balanced (the paper's settings)
  opt.max_depth = max_depth;
  opt.random_state = seed;
  ASSIGN_OR_RETURN(run.model, tree::FitDecisionTree(rows.rows, opt));
  const Eigen::MatrixXd in = TestInputs(data, test_c, rows.history);
  std::map<std::string, int> class_of;
  for (size_t i = 0; i < data.classes.size(); ++i) class_of[data.classes[i]] = static_cast<int>(i);
  std::vector<int> pred(static_cast<size_t>(in.rows()));
  std::vector<metrics::PathSummary> summaries;
  for (int r = 0; r < in.rows(); ++r) {
    run.inputs.push_back(RowVector(in, r));
    RETURN_IF_ERROR(run.model.CheckRow(run.inputs.back()));
    tree::DecisionPath p = run.model.Path(run.inputs.back());
    pred[r] = class_of.at(run.model.classes[p.predicted_class]);
    metrics::PathSummary s;
    for (const auto& st : p.steps) s.features.push_back(st.feature);
    summaries.push_back(std::move(s));
    run.paths.push_back(std::move(p));
  }
  ASSIGN_OR_RETURN(run.eval, Evaluate(data, pred));
  const metrics::ConceptMapping mapping{data.num_concepts()};
  ASSIGN_OR_RETURN(run.stats, metrics::ComputeTreeStats(summaries, run.model.num_internal_nodes(), mapping));
  ASSIGN_OR_RETURN(run.importance, metrics::ConceptImportance(summaries, run.model.num_features(), mapping));
  run.leaves = run.model.num_leaves();
  run.seconds = Since(t0);
  return run;
}

linear::LabeledData LinearRows(const TaskData& data, const Eigen::MatrixXd& x, bool history,
                               const std::vector<int>& episodes_in, int max_rows, uint64_t seed) {
  const std::vector<int> episodes = episodes_in.empty() ? EpisodesExcept(data, -1) : episodes_in;
  const int m = static_cast<int>(x.cols());
  // Enumerate (prev row, cur row, class) without materialising everything first.
  struct Pair {
    int prev, cur, cls;
  };
  std::vector<Pair> pairs;
  for (int e : episodes) {
    const auto& wins = data.train[e].windows;
    for (size_t t = 0; t < wins.size(); ++t) {
      const WindowRef& cur = wins[t];
      const WindowRef& prev = wins[t == 0 ? 0 : t - 1];
      for (int j = 0; j < cur.rows; ++j) {
        if (!history) {
          pairs.push_back({-1, cur.row_begin + j, cur.skill_class});
          continue;
        }
        for (int i = 0; i < prev.rows; ++i) pairs.push_back({prev.row_begin + i, cur.row_begin + j, cur.skill_class});
      }
    }
  }
  if (max_rows > 0 && static_cast<int>(pairs.size()) > max_rows) {
    // Uniform subset (partial Fisher-Yates with a seeded 64-bit generator), original order kept.
    std::mt19937_64 rng(seed ^ 0x5eed11ea7ULL);
    std::vector<int> idx(pairs.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int>(i);
    for (int i = 0; i < max_rows; ++i) {
      const size_t j = i + static_cast<size_t>(rng() % (idx.size() - i));
      std::swap(idx[i], idx[j]);
    }
    idx.resize(max_rows);
    std::sort(idx.begin(), idx.end());
    std::vector<Pair> kept;
    kept.reserve(max_rows);
    for (int i : idx) kept.push_back(pairs[i]);
    pairs.swap(kept);
  }
  linear::LabeledData out;
  out.X.resize(static_cast<int>(pairs.size()), history ? 2 * m : m);
  out.y.reserve(pairs.size());
  for (size_t r = 0; r < pairs.size(); ++r) {
    if (history) {
      out.X.row(r).head(m) = x.row(pairs[r].prev);
      out.X.row(r).tail(m) = x.row(pairs[r].cur);
    } else {
      out.X.row(r) = x.row(pairs[r].cur);
    }
    out.y.push_back(pairs[r].cls);
  }
  return out;
}

absl::StatusOr<LinearRun> FitAndEvaluateLinear(const TaskData& data, const Eigen::MatrixXd& train_x,
                                               const Eigen::MatrixXd& test_x, bool history, const LinearConfig& cfg) {
  const auto t0 = Clock::now();
  const int k = static_cast<int>(data.classes.size());
  if (k < 2) return absl::FailedPreconditionError("a linear head needs at least two skills");
  const int m = data.num_concepts();
  LinearRun run;
  run.history = history;
  linear::SagaOptions saga;
  saga.alpha = cfg.alpha;
  saga.learning_rate = cfg.learning_rate;
  saga.batch_size = cfg.batch_size;
  saga.max_epochs = cfg.max_epochs;
  saga.seed = cfg.seed;
  linear::PathOptions po;
  po.saga = saga;
  po.num_lambdas = cfg.path_points;
  po.epsilon = cfg.path_epsilon;
  po.concepts_per_frame = m;
  using Sel = LinearConfig::Selection;
  switch (cfg.selection) {
    case Sel::kWongTolerance: {
      const int n_eps = static_cast<int>(data.train.size());
      const int val_ep = n_eps >= 2 ? n_eps - 1 : -1;
      const linear::LabeledData train =
          LinearRows(data, train_x, history, EpisodesExcept(data, val_ep), cfg.max_rows, cfg.seed);
      const linear::LabeledData val =
          val_ep >= 0 ? LinearRows(data, train_x, history, {val_ep}, cfg.max_rows, cfg.seed + 1) : train;
      run.train_rows = static_cast<int>(train.y.size());
      ASSIGN_OR_RETURN(linear::RegularizationPath path, linear::FitPath(train, k, po, &val));
      ASSIGN_OR_RETURN(size_t i, linear::SelectSparsestWithinTolerance(path, cfg.tolerance));
      run.model = path.ModelAt(i);
      run.lambda = path.points[i].lambda;
      run.path_index = static_cast<int>(i);
      run.path_size = static_cast<int>(path.points.size());
      break;
    }
    case Sel::kConceptsPerClass: {
      const linear::LabeledData train = LinearRows(data, train_x, history, {}, cfg.max_rows, cfg.seed);
      run.train_rows = static_cast<int>(train.y.size());
      ASSIGN_OR_RETURN(linear::RegularizationPath path, linear::FitPath(train, k, po, nullptr));
      size_t best = 0;
      for (size_t i = 0; i < path.points.size(); ++i)
        if (path.points[i].stats.concepts_per_class <= cfg.max_concepts_per_class) best = i;
      run.model = path.ModelAt(best);
      run.lambda = path.points[best].lambda;
      run.path_index = static_cast<int>(best);
      run.path_size = static_cast<int>(path.points.size());
      break;
    }
    case Sel::kFixedLambda: {
      const linear::LabeledData train = LinearRows(data, train_x, history, {}, cfg.max_rows, cfg.seed);
      run.train_rows = static_cast<int>(train.y.size());
      ASSIGN_OR_RETURN(run.model, linear::FitAtLambda(train, k, cfg.lambda, saga));
      run.lambda = cfg.lambda;
      break;
    }
  }
  ASSIGN_OR_RETURN(std::vector<int> pred, run.model.Predict(TestInputs(data, test_x, history)));
  ASSIGN_OR_RETURN(run.eval, Evaluate(data, pred));
  ASSIGN_OR_RETURN(run.stats, linear::ComputeSparsityStats(run.model.weight, 1e-5, m));
  run.concept_weight.assign(m, 0.0);
  for (int j = 0; j < run.model.weight.cols(); ++j)
    run.concept_weight[j % m] += run.model.weight.col(j).cwiseAbs().sum();
  run.seconds = Since(t0);
  return run;
}

std::string FormatPathStep(const tree::PathStep& s) {
  return absl::StrFormat("%s %s %.3f (%.3f)", s.feature_name, s.branch == tree::Branch::kLeft ? "<=" : ">",
                         s.threshold, s.value);
}

namespace {

// The fewest concept edits that make the tree choose `skill` (tree/counterfactual.h); -1 when
// no leaf predicts it.
absl::StatusOr<int> CounterfactualEdits(const tree::TreeModel& model, std::span<const double> row,
                                        const std::string& skill) {
  absl::StatusOr<tree::Counterfactual> cf = tree::FindCounterfactual(model, row, skill);
  if (absl::IsNotFound(cf.status())) return -1;
  RETURN_IF_ERROR(cf.status());
  return static_cast<int>(cf->edits.size());
}

}  // namespace

absl::StatusOr<InterventionSummary> StudyInterventions(const TaskData& data, const TreeRun& run) {
  InterventionSummary s;
  const int m = data.num_concepts();
  for (size_t e = 0; e < data.test.size(); ++e) {
    const TestEpisode& ep = data.test[e];
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      const TestStep& st = ep.steps[k];
      const tree::DecisionPath& path = run.paths[st.row];
      const std::string& predicted = run.model.classes[path.predicted_class];
      if (predicted == st.expected) continue;
      ++s.errors;
      InterventionCase c;
      c.episode = static_cast<int>(e);
      c.step = static_cast<int>(k);
      c.expected = st.expected;
      c.predicted = predicted;
      ASSIGN_OR_RETURN(c.counterfactual_edits, CounterfactualEdits(run.model, run.inputs[st.row], st.expected));
      if (c.counterfactual_edits >= 0) {
        ++s.counterfactuals;
        s.counterfactual_edits += c.counterfactual_edits;
      }
      absl::StatusOr<tree::Diagnosis> d = tree::Diagnose(run.model, run.inputs[st.row], st.expected, run.history, m);
      if (!d.ok()) {
        if (d.status().code() != absl::StatusCode::kNotFound) return d.status();
        s.cases.push_back(std::move(c));  // no leaf predicts the expected skill
        continue;
      }
      c.diagnosed = true;
      ++s.diagnosed;
      c.concept_name = data.task->concepts[d->concept_ref.concept_index];
      c.is_history = d->concept_ref.is_history;
      c.value = d->value;
      c.threshold = d->threshold;
      c.suggested = d->suggested_value;
      c.edits = static_cast<int>(d->edits.size());
      s.single_edit += d->single_edit ? 1 : 0;
      ASSIGN_OR_RETURN(tree::Intervention iv, tree::Intervene(run.model, run.inputs[st.row], d->edits));
      c.after = run.model.classes[iv.after.predicted_class];
      for (const auto& ps : iv.before.steps) c.path_before.push_back(FormatPathStep(ps));
      for (const auto& ps : iv.after.steps) c.path_after.push_back(FormatPathStep(ps));
      c.fixed = c.after == st.expected;
      s.fixed += c.fixed ? 1 : 0;
      // Ground truth of the edited concept at the frame it describes (the first step's
      // history copy is a copy of the current frame).
      const TestStep& frame = c.is_history && k > 0 ? ep.steps[k - 1] : st;
      c.truth = frame.truth[d->concept_ref.concept_index];
      c.truth_agrees = (d->suggested_value > 0.5) == (c.truth == 1);
      s.truth_agrees += c.truth_agrees ? 1 : 0;
      s.cases.push_back(std::move(c));
    }
  }
  return s;
}

}  // namespace concepttree::experiment
