// Episode-level evaluation metrics (paper Sec. 4.1 "Evaluation Metrics").
//
// Completion rate of an episode with T decisions (paper Eq.):
//   CR = (1/T) · max{ m : a_t = a*_t for all t ≤ m },   m = 0 if step 1 is wrong.
// The evaluation protocol executes the ground-truth skill after a wrong
// prediction, so later steps are still predicted and count for step accuracy,
// but not for CR.
//
// Aggregation over seeds: mean ± std with the population std (divide by n,
// numpy's default). The paper's tables imply it: e.g. UC 5.40 ± 0.49 over 5
// seeds is {5,5,5,6,6} (population 0.490, sample 0.548), and 14.00 ± 1.10 is
// population std of integers (no 5 integers with mean 14 give sample std 1.10).
//
// Usage:
//   ASSIGN_OR_RETURN(double cr, metrics::CompletionRate(pred, expected));
//   ASSIGN_OR_RETURN(double seed_cr, metrics::MeanCompletionRate(episodes));
//   ASSIGN_OR_RETURN(metrics::MeanStd s, metrics::ComputeMeanStd(per_seed_cr));
//   // "%.2f ± %.2f" of 100·s.mean, 100·s.std
//
// Thread-safety: pure functions over their arguments.
#pragma once

#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::metrics {

// One evaluated episode: the policy's prediction and the expert skill at each
// decision step, in order.
struct EpisodeResult {
  std::vector<int> predicted;
  std::vector<int> expected;
};

// Length of the longest correct prefix (number of leading steps with
// predicted == expected). Sizes must match and be > 0.
absl::StatusOr<int> CorrectPrefixLength(const std::vector<int>& predicted,
                                        const std::vector<int>& expected);

// CR in [0, 1].
absl::StatusOr<double> CompletionRate(const std::vector<int>& predicted,
                                      const std::vector<int>& expected);
absl::StatusOr<double> CompletionRate(const EpisodeResult& episode);

// Mean CR over the episodes of one run (one seed). At least one episode.
absl::StatusOr<double> MeanCompletionRate(const std::vector<EpisodeResult>& episodes);

// Fraction of steps predicted correctly in one episode.
absl::StatusOr<double> StepAccuracy(const std::vector<int>& predicted,
                                    const std::vector<int>& expected);

// Fraction of all steps of all episodes predicted correctly (pooled).
absl::StatusOr<double> PooledStepAccuracy(const std::vector<EpisodeResult>& episodes);

// Accuracy at each step position t (0-based) across the episodes that reach
// it; size = the longest episode's length.
absl::StatusOr<std::vector<double>> AccuracyByStep(const std::vector<EpisodeResult>& episodes);

enum class StdKind {
  kPopulation,  // divide by n (default; numpy.std default; the paper's tables)
  kSample,      // divide by n − 1 (needs n >= 2)
};

struct MeanStd {
  double mean = 0.0;
  double std = 0.0;
  int n = 0;
};

// Mean and std of `values` (non-empty, finite).
absl::StatusOr<MeanStd> ComputeMeanStd(const std::vector<double>& values,
                                       StdKind kind = StdKind::kPopulation);

}  // namespace concepttree::metrics
