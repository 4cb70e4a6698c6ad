#include "common/tree/history.h"

#include "absl/strings/str_cat.h"

namespace concepttree::tree {
namespace {

absl::Status CheckEpisodes(const std::vector<Episode>& episodes, size_t m) {
  if (m == 0) return absl::InvalidArgumentError("no concept names given");
  if (episodes.empty()) return absl::InvalidArgumentError("no episodes given");
  for (size_t e = 0; e < episodes.size(); ++e) {
    if (episodes[e].empty()) return absl::InvalidArgumentError(absl::StrCat("episode ", e, " has no skill windows"));
    for (size_t t = 0; t < episodes[e].size(); ++t) {
      const SkillWindow& w = episodes[e][t];
      if (w.frames.empty())
        return absl::InvalidArgumentError(
            absl::StrCat("episode ", e, ", step ", t, " (", w.skill, ") has no frames"));
      for (size_t f = 0; f < w.frames.size(); ++f)
        if (w.frames[f].size() != m)
          return absl::InvalidArgumentError(absl::StrCat("episode ", e, ", step ", t, ", frame ", f, " has ",
                                                         w.frames[f].size(), " concept values, expected ", m));
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<std::string> HistoryFeatureNames(const std::vector<std::string>& names) {
  std::vector<std::string> out;
  out.reserve(2 * names.size());
  for (const auto& n : names) out.push_back(absl::StrCat(kHistoryPrefix, n));
  for (const auto& n : names) out.push_back(n);
  return out;
}

absl::StatusOr<TrainingSet> BuildHistoryRows(const std::vector<Episode>& episodes,
                                             const std::vector<std::string>& names) {
  const size_t m = names.size();
  if (auto s = CheckEpisodes(episodes, m); !s.ok()) return s;
  TrainingSet ts;
  ts.feature_names = HistoryFeatureNames(names);
  size_t rows = 0;
  for (const auto& ep : episodes)
    for (size_t t = 0; t < ep.size(); ++t) rows += ep[t].frames.size() * ep[t == 0 ? 0 : t - 1].frames.size();
  ts.values.reserve(rows * 2 * m);
  ts.labels.reserve(rows);
  for (const auto& ep : episodes) {
    for (size_t t = 0; t < ep.size(); ++t) {
      const SkillWindow& prev = ep[t == 0 ? 0 : t - 1];
      const SkillWindow& cur = ep[t];
      for (const auto& hp : prev.frames) {
        for (const auto& hc : cur.frames) {
          ts.values.insert(ts.values.end(), hp.begin(), hp.end());
          ts.values.insert(ts.values.end(), hc.begin(), hc.end());
          ts.labels.push_back(cur.skill);
        }
      }
    }
  }
  return ts;
}

absl::StatusOr<TrainingSet> BuildFrameRows(const std::vector<Episode>& episodes,
                                           const std::vector<std::string>& names) {
  if (auto s = CheckEpisodes(episodes, names.size()); !s.ok()) return s;
  TrainingSet ts;
  ts.feature_names = names;
  for (const auto& ep : episodes)
    for (const auto& w : ep)
      for (const auto& f : w.frames) {
        ts.values.insert(ts.values.end(), f.begin(), f.end());
        ts.labels.push_back(w.skill);
      }
  return ts;
}

std::vector<double> HistoryInput(const std::optional<std::vector<double>>& prev, const std::vector<double>& cur) {
  std::vector<double> x;
  x.reserve(2 * cur.size());
  const std::vector<double>& p = prev.has_value() ? *prev : cur;
  x.insert(x.end(), p.begin(), p.end());
  x.insert(x.end(), cur.begin(), cur.end());
  return x;
}

ConceptRef ResolveFeature(int feature, int num_concepts, bool history) {
  if (!history || num_concepts <= 0) return {feature, false};
  if (feature < num_concepts) return {feature, true};
  return {feature - num_concepts, false};
}

}  // namespace concepttree::tree
