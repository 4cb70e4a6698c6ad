#include "common/pipeline/training_data.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/metrics/episode_metrics.h"
#include "common/util/status_macros.h"

namespace concepttree::pipeline {
namespace {

// One window's features and labels, its frames in window order.
absl::StatusOr<WindowData> AssembleWindow(const std::string& episode_id, const std::string& skill,
                                          const std::vector<const v1::Frame*>& frames, const FrameFeatures& features,
                                          const FrameLabels& labels, const std::vector<std::string>& concept_names,
                                          int feature_dim, const std::string& annotator) {
  WindowData w;
  w.skill = skill;
  const auto rows = static_cast<int64_t>(frames.size());
  w.features.resize(rows, feature_dim);
  w.labels.resize(rows, static_cast<int64_t>(concept_names.size()));
  for (int64_t i = 0; i < rows; ++i) {
    const int64_t frame_id = frames[static_cast<size_t>(i)]->frame_id();
    const auto fit = features.find(frame_id);
    if (fit == features.end() || static_cast<int>(fit->second.size()) != feature_dim)
      return absl::FailedPreconditionError(absl::StrCat(
          "frame ", frame_id, " of episode '", episode_id, "' has ",
          fit == features.end() ? std::string("no features")
                                : absl::StrCat(fit->second.size(), "-d features"),
          " where the encoder gives ", feature_dim, "-d"));
    for (int j = 0; j < feature_dim; ++j) w.features(i, j) = fit->second[static_cast<size_t>(j)];
    const auto lit = labels.find(frame_id);
    if (lit == labels.end())
      return absl::FailedPreconditionError(absl::StrCat("frame ", frame_id, " of episode '", episode_id,
                                                        "' has no labels from annotator '", annotator, "'"));
    for (size_t k = 0; k < concept_names.size(); ++k) {
      if (lit->second[k] < 0)
        return absl::FailedPreconditionError(absl::StrCat("frame ", frame_id, " of episode '", episode_id,
                                                          "' has no label for '", concept_names[k],
                                                          "' from annotator '", annotator, "'"));
      w.labels(i, static_cast<int64_t>(k)) = lit->second[k];
    }
  }
  return w;
}

}  // namespace

void AddLabels(const std::vector<v1::Label>& labels, const std::vector<std::string>& concept_names,
               FrameLabels* out) {
  std::map<std::string, size_t> index;
  for (size_t k = 0; k < concept_names.size(); ++k) index[concept_names[k]] = k;
  for (const v1::Label& l : labels) {
    const auto it = index.find(l.concept_name());
    if (it == index.end()) continue;
    std::vector<double>& values = (*out)[l.frame_id()];
    if (values.empty()) values.assign(concept_names.size(), -1);
    values[it->second] = l.value();
  }
}

absl::StatusOr<EpisodeData> AssembleEpisode(const v1::Episode& info, const std::vector<v1::Frame>& frames,
                                            const FrameFeatures& features, const FrameLabels& labels,
                                            const std::vector<std::string>& concept_names, int feature_dim,
                                            const std::string& annotator) {
  EpisodeData ed;
  ed.episode_id = info.episode_id();
  std::map<int, std::vector<const v1::Frame*>> by_step;
  for (const v1::Frame& f : frames) by_step[f.has_step() ? f.step() : -1].push_back(&f);
  for (auto& [step, in_window] : by_step) {
    if (step < 0 || step >= info.steps_size())
      return absl::DataLossError(absl::StrCat("episode '", ed.episode_id, "': ",
                                              step < 0 ? std::string("a frame outside any skill window")
                                                       : absl::StrCat("a frame of step ", step),
                                              " but the episode has ", info.steps_size(), " steps"));
    std::sort(in_window.begin(), in_window.end(),
              [](const v1::Frame* a, const v1::Frame* b) { return a->window_index() < b->window_index(); });
    ASSIGN_OR_RETURN(WindowData w, AssembleWindow(ed.episode_id, info.steps(step).skill(), in_window, features,
                                                  labels, concept_names, feature_dim, annotator));
    ed.windows.push_back(std::move(w));
  }
  return ed;
}

size_t ValidationEpisodeCount(size_t episodes, double fraction) {
  if (episodes <= 1 || !(fraction > 0)) return 0;
  return std::min(episodes, std::max<size_t>(1, static_cast<size_t>(fraction * static_cast<double>(episodes))));
}

absl::StatusOr<DecisionFrameScore> ScoreOnDecisionFrames(const ConceptTreePolicy& policy,
                                                         const std::vector<EpisodeData>& episodes) {
  if (episodes.empty()) return absl::InvalidArgumentError("scoring needs at least one episode");
  std::vector<metrics::EpisodeResult> results;
  for (const EpisodeData& e : episodes) {
    metrics::EpisodeResult r;
    Eigen::VectorXd previous;
    for (size_t t = 0; t < e.windows.size(); ++t) {
      const WindowData& w = e.windows[t];
      if (w.features.rows() == 0)
        return absl::InvalidArgumentError(
            absl::StrCat("episode '", e.episode_id, "' step ", t, " has no frames to decide on"));
      std::vector<float> h(static_cast<size_t>(w.features.cols()));
      for (int64_t j = 0; j < w.features.cols(); ++j) h[static_cast<size_t>(j)] = static_cast<float>(w.features(0, j));
      ASSIGN_OR_RETURN(Eigen::VectorXd c, policy.Concepts(h));
      ASSIGN_OR_RETURN(const PolicyDecision d, policy.Decide(c, t == 0 ? nullptr : &previous));
      r.predicted.push_back(d.skill_index);
      r.expected.push_back(policy.tree().ClassIndex(w.skill));  // -1: a skill the tree never saw
      previous = std::move(c);
    }
    results.push_back(std::move(r));
  }
  DecisionFrameScore score;
  score.episodes = static_cast<int>(episodes.size());
  ASSIGN_OR_RETURN(score.completion_rate, metrics::MeanCompletionRate(results));
  ASSIGN_OR_RETURN(score.step_accuracy, metrics::PooledStepAccuracy(results));
  return score;
}

}  // namespace concepttree::pipeline
