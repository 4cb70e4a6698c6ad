#include "common/metrics/episode_metrics.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::metrics {
namespace {

absl::Status CheckEpisode(const std::vector<int>& predicted, const std::vector<int>& expected) {
  if (expected.empty()) return absl::InvalidArgumentError("episode has no steps (T = 0)");
  if (predicted.size() != expected.size()) {
    return absl::InvalidArgumentError(absl::StrCat("episode has ", predicted.size(),
                                                   " predictions for ", expected.size(),
                                                   " expected skills"));
  }
  return absl::OkStatus();
}

absl::Status CheckEpisodes(const std::vector<EpisodeResult>& episodes) {
  if (episodes.empty()) return absl::InvalidArgumentError("no episodes");
  for (size_t e = 0; e < episodes.size(); ++e) {
    absl::Status s = CheckEpisode(episodes[e].predicted, episodes[e].expected);
    if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat("episode ", e, ": ", s.message()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<int> CorrectPrefixLength(const std::vector<int>& predicted,
                                        const std::vector<int>& expected) {
  RETURN_IF_ERROR(CheckEpisode(predicted, expected));
  int m = 0;
  while (m < static_cast<int>(expected.size()) && predicted[m] == expected[m]) ++m;
  return m;
}

absl::StatusOr<double> CompletionRate(const std::vector<int>& predicted,
                                      const std::vector<int>& expected) {
  ASSIGN_OR_RETURN(int m, CorrectPrefixLength(predicted, expected));
  return static_cast<double>(m) / static_cast<double>(expected.size());
}

absl::StatusOr<double> CompletionRate(const EpisodeResult& episode) {
  return CompletionRate(episode.predicted, episode.expected);
}

absl::StatusOr<double> MeanCompletionRate(const std::vector<EpisodeResult>& episodes) {
  RETURN_IF_ERROR(CheckEpisodes(episodes));
  double sum = 0.0;
  for (const EpisodeResult& e : episodes) {
    ASSIGN_OR_RETURN(double cr, CompletionRate(e));
    sum += cr;
  }
  return sum / static_cast<double>(episodes.size());
}

absl::StatusOr<double> StepAccuracy(const std::vector<int>& predicted,
                                    const std::vector<int>& expected) {
  RETURN_IF_ERROR(CheckEpisode(predicted, expected));
  int correct = 0;
  for (size_t t = 0; t < expected.size(); ++t) correct += predicted[t] == expected[t] ? 1 : 0;
  return static_cast<double>(correct) / static_cast<double>(expected.size());
}

absl::StatusOr<double> PooledStepAccuracy(const std::vector<EpisodeResult>& episodes) {
  RETURN_IF_ERROR(CheckEpisodes(episodes));
  long correct = 0, total = 0;
  for (const EpisodeResult& e : episodes) {
    for (size_t t = 0; t < e.expected.size(); ++t) correct += e.predicted[t] == e.expected[t];
    total += static_cast<long>(e.expected.size());
  }
  return static_cast<double>(correct) / static_cast<double>(total);
}

absl::StatusOr<std::vector<double>> AccuracyByStep(const std::vector<EpisodeResult>& episodes) {
  RETURN_IF_ERROR(CheckEpisodes(episodes));
  size_t longest = 0;
  for (const EpisodeResult& e : episodes) longest = std::max(longest, e.expected.size());
  std::vector<double> correct(longest, 0.0), count(longest, 0.0);
  for (const EpisodeResult& e : episodes) {
    for (size_t t = 0; t < e.expected.size(); ++t) {
      correct[t] += e.predicted[t] == e.expected[t] ? 1.0 : 0.0;
      count[t] += 1.0;
    }
  }
  for (size_t t = 0; t < longest; ++t) correct[t] /= count[t];
  return correct;
}

absl::StatusOr<MeanStd> ComputeMeanStd(const std::vector<double>& values, StdKind kind) {
  if (values.empty()) return absl::InvalidArgumentError("mean/std of no values");
  for (size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("value ", i, " = ", values[i], " is not finite"));
    }
  }
  const double n = static_cast<double>(values.size());
  if (kind == StdKind::kSample && values.size() < 2) {
    return absl::InvalidArgumentError("sample std needs at least 2 values, got 1");
  }
  MeanStd out;
  out.n = static_cast<int>(values.size());
  double sum = 0.0;
  for (double v : values) sum += v;
  out.mean = sum / n;
  double ss = 0.0;
  for (double v : values) ss += (v - out.mean) * (v - out.mean);
  out.std = std::sqrt(ss / (kind == StdKind::kPopulation ? n : n - 1.0));
  return out;
}

}  // namespace concepttree::metrics
