#include "common/pipeline/concept_tree.h"

#include <ctime>
#include <map>

#include "absl/strings/str_cat.h"
#include "common/concept/held_out.h"
#include "common/concept/trainer.h"
#include "common/model/model_file.h"
#include "common/tree/history.h"
#include "common/util/status_macros.h"

namespace concepttree::pipeline {

double DefaultWeightDecay(std::string_view encoder_kind) { return encoder_kind == "onnx" ? 0.1 : 0.0; }

void ConceptLayerToProto(const concept_layer::ConceptLayer& layer, v1::ConceptLayerParams* out) {
  out->Clear();
  out->set_num_concepts(layer.num_concepts());
  out->set_feature_dim(layer.input_dim());
  for (int k = 0; k < layer.num_concepts(); ++k)
    for (int j = 0; j < layer.input_dim(); ++j) out->add_weights(layer.W(k, j));
  for (int k = 0; k < layer.num_concepts(); ++k) {
    out->add_scale(layer.p(k));
    out->add_offset(layer.q(k));
  }
}

absl::StatusOr<concept_layer::ConceptLayer> ConceptLayerFromProto(const v1::ConceptLayerParams& p) {
  const int m = p.num_concepts(), d = p.feature_dim();
  if (m <= 0 || d <= 0 || p.weights_size() != static_cast<int64_t>(m) * d || p.scale_size() != m ||
      p.offset_size() != m)
    return absl::DataLossError(absl::StrCat("concept layer arrays do not match its shape ", m, " x ", d));
  concept_layer::ConceptLayer l;
  l.W.resize(m, d);
  l.p.resize(m);
  l.q.resize(m);
  for (int k = 0; k < m; ++k) {
    for (int j = 0; j < d; ++j) l.W(k, j) = p.weights(k * d + j);
    l.p(k) = p.scale(k);
    l.q(k) = p.offset(k);
  }
  RETURN_IF_ERROR(l.Validate());
  return l;
}

absl::StatusOr<tree::TreeModel> FitTreeOnConcepts(const std::vector<std::vector<tree::SkillWindow>>& episodes,
                                                  const std::vector<std::string>& names, bool history,
                                                  const tree::TreeOptions& options) {
  ASSIGN_OR_RETURN(tree::TrainingSet rows,
                   history ? tree::BuildHistoryRows(episodes, names) : tree::BuildFrameRows(episodes, names));
  return tree::FitDecisionTree(rows, options);
}

namespace {

using LayerTrainFn = std::function<absl::StatusOr<concept_layer::TrainResult>(
    const Eigen::MatrixXd&, const Eigen::MatrixXd&, const std::vector<int>&, const concept_layer::TrainOptions&)>;

// Each episode's rows of (h, y, skills) read by a layer trained on the other episodes' rows.
absl::StatusOr<Eigen::MatrixXd> HeldOutTrainingConcepts(const std::vector<EpisodeData>& episodes,
                                                        const Eigen::MatrixXd& h, const Eigen::MatrixXd& y,
                                                        const std::vector<int>& skills,
                                                        concept_layer::TrainOptions co, const LayerTrainFn& train) {
  std::vector<int> episode_of_row;
  episode_of_row.reserve(static_cast<size_t>(h.rows()));
  for (size_t e = 0; e < episodes.size(); ++e)
    for (const auto& w : episodes[e].windows) episode_of_row.insert(episode_of_row.end(), w.features.rows(), e);
  co.on_progress = nullptr;  // the main layer reported its progress; these run silently
  auto train_without = [&](const std::vector<bool>& keep) -> absl::StatusOr<concept_layer::ConceptLayer> {
    std::vector<Eigen::Index> rows;
    for (size_t i = 0; i < keep.size(); ++i)
      if (keep[i]) rows.push_back(static_cast<Eigen::Index>(i));
    Eigen::MatrixXd hk(static_cast<Eigen::Index>(rows.size()), h.cols()), yk(hk.rows(), y.cols());
    std::vector<int> sk;
    sk.reserve(rows.size());
    for (size_t k = 0; k < rows.size(); ++k) {
      hk.row(static_cast<Eigen::Index>(k)) = h.row(rows[k]);
      yk.row(static_cast<Eigen::Index>(k)) = y.row(rows[k]);
      sk.push_back(skills[rows[k]]);
    }
    ASSIGN_OR_RETURN(concept_layer::TrainResult r, train(hk, yk, sk, co));
    return std::move(r.layer);
  };
  return concept_layer::HeldOutConcepts(h, episode_of_row, train_without);
}

// The episodes' windows with their frames' concept rows of c (rows in episode, window order).
std::vector<std::vector<tree::SkillWindow>> ConceptEpisodes(const std::vector<EpisodeData>& episodes,
                                                            const Eigen::MatrixXd& c) {
  std::vector<std::vector<tree::SkillWindow>> out;
  Eigen::Index row = 0;
  for (const auto& ep : episodes) {
    std::vector<tree::SkillWindow> wins;
    for (const auto& w : ep.windows) {
      tree::SkillWindow sw;
      sw.skill = w.skill;
      for (Eigen::Index i = 0; i < w.features.rows(); ++i, ++row) {
        std::vector<double> v(static_cast<size_t>(c.cols()));
        for (Eigen::Index k = 0; k < c.cols(); ++k) v[k] = c(row, k);
        sw.frames.push_back(std::move(v));
      }
      wins.push_back(std::move(sw));
    }
    out.push_back(std::move(wins));
  }
  return out;
}

}  // namespace

absl::StatusOr<DecisionConceptsChoice> ChooseDecisionConcepts(
    const std::vector<std::vector<tree::SkillWindow>>& in_sample,
    const std::vector<std::vector<tree::SkillWindow>>& held_out, const std::vector<std::string>& names, bool history,
    const tree::TreeOptions& options) {
  if (in_sample.size() != held_out.size() || in_sample.size() < 2)
    return absl::InvalidArgumentError(absl::StrCat("choosing decision concepts needs two readings of the same ",
                                                   "episodes, at least two: got ", in_sample.size(), " and ",
                                                   held_out.size()));
  int right_in = 0, right_out = 0, decisions = 0;
  for (size_t e = 0; e < held_out.size(); ++e) {
    std::vector<std::vector<tree::SkillWindow>> fit_in, fit_out;
    for (size_t o = 0; o < held_out.size(); ++o)
      if (o != e) fit_in.push_back(in_sample[o]), fit_out.push_back(held_out[o]);
    ASSIGN_OR_RETURN(tree::TreeModel t_in, FitTreeOnConcepts(fit_in, names, history, options));
    ASSIGN_OR_RETURN(tree::TreeModel t_out, FitTreeOnConcepts(fit_out, names, history, options));
    const auto& wins = held_out[e];
    for (size_t t = 0; t < wins.size(); ++t) {
      if (wins[t].frames.empty() || (t > 0 && wins[t - 1].frames.empty()))
        return absl::InvalidArgumentError(absl::StrCat("episode ", e, " window ", t, " has no frames"));
      const std::vector<double>& cur = wins[t].frames[0];
      const std::vector<double> input =
          history ? tree::HistoryInput(t == 0 ? std::nullopt : std::optional(wins[t - 1].frames[0]), cur) : cur;
      ++decisions;
      right_in += t_in.classes[t_in.Predict(input)] == wins[t].skill;
      right_out += t_out.classes[t_out.Predict(input)] == wins[t].skill;
    }
  }
  DecisionConceptsChoice c;
  c.in_sample_accuracy = static_cast<double>(right_in) / std::max(1, decisions);
  c.held_out_accuracy = static_cast<double>(right_out) / std::max(1, decisions);
  c.held_out = right_out > right_in;
  return c;
}

namespace {

// The training frames of every episode stacked in (episode, window, frame) order.
struct StackedRows {
  Eigen::MatrixXd h, y;     // n x d features, n x M labels
  std::vector<int> skills;  // n skill ids (the tree's sorted class order)
  int num_skills = 0;
};

absl::StatusOr<StackedRows> StackEpisodes(const std::vector<EpisodeData>& episodes, int m) {
  std::map<std::string, int> skill_ids;
  int64_t n = 0;
  int d = -1;
  for (const auto& ep : episodes) {
    if (ep.windows.empty())
      return absl::InvalidArgumentError(absl::StrCat("episode '", ep.episode_id, "' has no skill windows"));
    for (size_t t = 0; t < ep.windows.size(); ++t) {
      const auto& w = ep.windows[t];
      if (w.features.rows() == 0)
        return absl::InvalidArgumentError(absl::StrCat("episode '", ep.episode_id, "' step ", t, " has no frames"));
      if (d < 0) d = static_cast<int>(w.features.cols());
      if (w.features.cols() != d)
        return absl::InvalidArgumentError(absl::StrCat("episode '", ep.episode_id, "' step ", t, ": features are ",
                                                       w.features.cols(), "-d, expected ", d));
      if (w.labels.rows() != w.features.rows() || w.labels.cols() != m)
        return absl::InvalidArgumentError(absl::StrCat("episode '", ep.episode_id, "' step ", t, ": labels are ",
                                                       w.labels.rows(), " x ", w.labels.cols(), ", expected ",
                                                       w.features.rows(), " x ", m));
      skill_ids.emplace(w.skill, 0);
      n += w.features.rows();
    }
  }
  int next = 0;
  for (auto& [s, id] : skill_ids) id = next++;
  StackedRows r;
  r.num_skills = next;
  r.h.resize(n, d);
  r.y.resize(n, m);
  r.skills.reserve(n);
  int64_t row = 0;
  for (const auto& ep : episodes)
    for (const auto& w : ep.windows) {
      r.h.middleRows(row, w.features.rows()) = w.features;
      r.y.middleRows(row, w.labels.rows()) = w.labels;
      r.skills.insert(r.skills.end(), w.features.rows(), skill_ids[w.skill]);
      row += w.features.rows();
    }
  return r;
}

concept_layer::TrainOptions LayerOptions(const TrainOptions& options, int num_skills) {
  concept_layer::TrainOptions co;
  co.lambda = options.lambda;
  co.steps = options.steps;
  co.batch_size = options.batch_size;
  co.learning_rate = options.learning_rate;
  co.seed = options.seed;
  co.num_skills = num_skills;
  co.cancel = options.cancel;
  co.weight_decay = options.weight_decay;
  co.label_smoothing = options.label_smoothing;
  if (options.on_progress) {
    co.on_progress = [&options](const concept_layer::TrainProgress& p) {
      options.on_progress({"concept_layer", p.step, p.total_steps, p.loss});
    };
  }
  return co;
}

// Tree rows of every (frame of step t-1, frame of step t) pair with history, else one per frame.
int64_t TreeRowCount(const std::vector<std::vector<tree::SkillWindow>>& episodes, bool history) {
  int64_t rows = 0;
  for (const auto& ep : episodes)
    for (size_t i = 0; i < ep.size(); ++i)
      rows += history ? static_cast<int64_t>(ep[i].frames.size() * ep[i == 0 ? 0 : i - 1].frames.size())
                      : static_cast<int64_t>(ep[i].frames.size());
  return rows;
}

struct Trained {
  concept_layer::TrainResult layer;
  tree::TreeModel tree;
  tree::TreeOptions tree_options;
  std::vector<std::vector<tree::SkillWindow>> tree_episodes;  // the concept values the tree was fitted on
  std::optional<DecisionConceptsChoice> choice;
};

v1::ModelFile ModelFileFor(const Trained& t, const std::vector<EpisodeData>& episodes,
                           const std::vector<std::string>& names, const std::string& task,
                           const v1::EncoderInfo& encoder, const StackedRows& rows, const TrainOptions& options) {
  v1::ModelFile mf;
  mf.set_format_version(model::kModelFormatVersion);
  auto* cs = mf.mutable_concept_set();
  cs->set_task(task);
  cs->set_version(1);
  for (const auto& nm : names) cs->add_names(nm);
  *mf.mutable_encoder() = encoder;
  mf.mutable_encoder()->set_dim(static_cast<int>(rows.h.cols()));
  ConceptLayerToProto(t.layer.layer, mf.mutable_concept_layer());
  model::TreeToProto(t.tree, mf.mutable_tree());
  mf.set_history(options.history);
  auto* tr = mf.mutable_training();
  tr->set_skill_loss_weight(options.lambda);
  tr->set_max_depth(t.tree_options.max_depth);
  tr->set_criterion(model::CriterionToProto(t.tree_options.criterion));
  tr->set_class_weight(model::ClassWeightToProto(t.tree_options.class_weight));
  tr->set_seed(options.seed);
  tr->set_num_frames(rows.h.rows());
  tr->set_num_tree_rows(TreeRowCount(t.tree_episodes, options.history));
  for (const auto& ep : episodes) tr->add_episode_ids(ep.episode_id);
  tr->set_created_unix_s(std::time(nullptr));
  tr->set_writer("concepttree 0.1.0");
  (*tr->mutable_metrics())["train_bce"] = t.layer.final_full.bce;
  (*tr->mutable_metrics())["train_ce"] = t.layer.final_full.ce;
  if (t.choice) {
    (*tr->mutable_metrics())["decision_concepts_held_out"] = t.choice->held_out ? 1 : 0;
    (*tr->mutable_metrics())["loo_step_accuracy_in_sample"] = t.choice->in_sample_accuracy;
    (*tr->mutable_metrics())["loo_step_accuracy_held_out"] = t.choice->held_out_accuracy;
  }
  return mf;
}

}  // namespace

absl::StatusOr<v1::ModelFile> TrainConceptTree(const std::vector<EpisodeData>& episodes,
                                               const std::vector<std::string>& names, const std::string& task,
                                               const v1::EncoderInfo& encoder, const TrainOptions& options) {
  if (episodes.empty()) return absl::InvalidArgumentError("no training episodes");
  if (names.empty()) return absl::InvalidArgumentError("empty concept set");
  ASSIGN_OR_RETURN(const StackedRows rows, StackEpisodes(episodes, static_cast<int>(names.size())));
  const concept_layer::TrainOptions co = LayerOptions(options, rows.num_skills);
  std::optional<concept_layer::FeatureTransform> transform;
  if (options.condition_inputs) {
    if (options.on_progress) options.on_progress({"concept_layer", 0, options.steps, 0});
    ASSIGN_OR_RETURN(transform, concept_layer::FitFeatureTransform(rows.h, options.input));
  }
  auto train = [&](const Eigen::MatrixXd& h_rows, const Eigen::MatrixXd& y_rows, const std::vector<int>& s_rows,
                   const concept_layer::TrainOptions& o) {
    return transform ? concept_layer::TrainWithTransform(*transform, h_rows, y_rows, s_rows, o)
                     : concept_layer::Train(h_rows, y_rows, s_rows, o);
  };
  auto canceled = [&] { return options.cancel && options.cancel->load(); };
  Trained t;
  ASSIGN_OR_RETURN(t.layer, train(rows.h, rows.y, rows.skills, co));
  if (canceled()) return absl::CancelledError("training canceled");

  if (options.on_progress) options.on_progress({"concepts", 0, 1, 0});
  ASSIGN_OR_RETURN(const Eigen::MatrixXd c_in, t.layer.layer.ForwardBatch(rows.h));
  t.tree_episodes = ConceptEpisodes(episodes, c_in);
  t.tree_options = options.tree;
  t.tree_options.random_state = options.seed;
  if (options.held_out_decision_concepts && episodes.size() >= 2) {
    ASSIGN_OR_RETURN(const Eigen::MatrixXd c_out,
                     HeldOutTrainingConcepts(episodes, rows.h, rows.y, rows.skills, co, train));
    if (canceled()) return absl::CancelledError("training canceled");
    std::vector<std::vector<tree::SkillWindow>> held_eps = ConceptEpisodes(episodes, c_out);
    if (options.choose_decision_concepts) {
      ASSIGN_OR_RETURN(t.choice,
                       ChooseDecisionConcepts(t.tree_episodes, held_eps, names, options.history, t.tree_options));
      if (t.choice->held_out) t.tree_episodes = std::move(held_eps);
    } else {
      t.tree_episodes = std::move(held_eps);
    }
  }
  if (options.on_progress) options.on_progress({"tree", 0, 1, 0});
  ASSIGN_OR_RETURN(t.tree, FitTreeOnConcepts(t.tree_episodes, names, options.history, t.tree_options));
  if (options.on_progress) options.on_progress({"tree", 1, 1, 0});
  v1::ModelFile mf = ModelFileFor(t, episodes, names, task, encoder, rows, options);
  RETURN_IF_ERROR(model::ValidateModelFile(mf));
  return mf;
}

absl::StatusOr<ConceptTreePolicy> ConceptTreePolicy::Load(const v1::ModelFile& model) {
  RETURN_IF_ERROR(model::ValidateModelFile(model));
  ConceptTreePolicy p;
  p.model_ = model;
  ASSIGN_OR_RETURN(p.tree_, model::TreeFromProto(model.tree()));
  p.history_ = model.history();
  p.concept_names_.assign(model.concept_set().names().begin(), model.concept_set().names().end());
  if (p.concept_names_.empty()) {
    // A tree-only model: its inputs are the concepts.
    const int m = p.history_ ? p.tree_.num_features() / 2 : p.tree_.num_features();
    for (int i = p.tree_.num_features() - m; i < p.tree_.num_features(); ++i)
      p.concept_names_.push_back(p.tree_.feature_names[i]);
  }
  if (model.has_concept_layer()) {
    ASSIGN_OR_RETURN(auto layer, ConceptLayerFromProto(model.concept_layer()));
    p.layer_ = std::move(layer);
  }
  return p;
}

absl::StatusOr<Eigen::VectorXd> ConceptTreePolicy::Concepts(const std::vector<float>& features) const {
  if (!layer_) return absl::FailedPreconditionError("this model has no concept layer (a tree-only model)");
  if (static_cast<int>(features.size()) != layer_->input_dim())
    return absl::InvalidArgumentError(absl::StrCat("feature vector has ", features.size(),
                                                   " values; the concept layer expects ", layer_->input_dim()));
  Eigen::VectorXd h(features.size());
  for (size_t i = 0; i < features.size(); ++i) h(i) = features[i];
  return layer_->Forward(h);
}

absl::StatusOr<Eigen::MatrixXd> ConceptTreePolicy::ConceptsBatch(const Eigen::MatrixXd& features) const {
  if (!layer_) return absl::FailedPreconditionError("this model has no concept layer (a tree-only model)");
  return layer_->ForwardBatch(features);
}

PolicyDecision ConceptTreePolicy::DecideOnInput(const std::vector<double>& input) const {
  PolicyDecision d;
  d.input = input;
  d.path = tree_.Path(input);
  d.skill_index = d.path.predicted_class;
  d.skill = tree_.classes[d.skill_index];
  d.leaf_distribution = tree_.PredictProba(input);
  const int m = static_cast<int>(concept_names_.size());
  for (const auto& s : d.path.steps) {
    const tree::ConceptRef ref = tree::ResolveFeature(s.feature, m, history_);
    PolicyStep ps;
    ps.step = s;
    ps.is_history = ref.is_history;
    ps.concept_name = ref.concept_index < m ? concept_names_[ref.concept_index] : s.feature_name;
    d.steps.push_back(std::move(ps));
  }
  return d;
}

absl::StatusOr<PolicyDecision> ConceptTreePolicy::Decide(const Eigen::VectorXd& c, const Eigen::VectorXd* prev) const {
  const int m = static_cast<int>(concept_names_.size());
  if (c.size() != m)
    return absl::InvalidArgumentError(absl::StrCat("concept vector has ", c.size(), " values; the model has ", m,
                                                   " concepts"));
  if (prev && prev->size() != m)
    return absl::InvalidArgumentError(absl::StrCat("previous concept vector has ", prev->size(),
                                                   " values; the model has ", m, " concepts"));
  std::vector<double> cur(c.data(), c.data() + m);
  std::vector<double> input;
  if (history_) {
    std::optional<std::vector<double>> p;
    if (prev) p = std::vector<double>(prev->data(), prev->data() + m);
    input = tree::HistoryInput(p, cur);
  } else {
    input = cur;
  }
  RETURN_IF_ERROR(tree_.CheckRow(input));
  return DecideOnInput(input);
}

int ConceptTreePolicy::FeatureIndex(const std::string& name, bool history_copy) const {
  const int m = static_cast<int>(concept_names_.size());
  for (int k = 0; k < m; ++k) {
    if (concept_names_[k] != name) continue;
    if (!history_) return history_copy ? -1 : k;
    return history_copy ? k : m + k;
  }
  return -1;
}

}  // namespace concepttree::pipeline
