// Interpretability statistics of a decision tree on test-time decisions
// (paper App. "Decision Tree vs. Sparse Linear Model" and "Concept Importance
// Analysis"). Independent of the tree library: callers pass the features
// tested along each test decision's path.
//
//   UC  = number of distinct concepts tested along the test-time decision
//         paths (union over all test steps);
//   IN  = number of internal (split) nodes of the tree;
//   APL = mean over test steps of the path length in internal nodes.
//   Concept importance: for each test step, count how often each concept is
//   tested on its path, divide by the path length (so the step's
//   contributions sum to 1), then average over all test steps. A step whose
//   path is empty (a root-leaf tree) contributes zeros but still counts in
//   the denominator.
//
// History inputs [c_{t−1}, c_t] have 2M features; with concepts_per_frame = M,
// feature j and j + M both count as concept j (for UC and importance). With
// concepts_per_frame = 0 every feature is its own concept.
//
// Usage:
//   std::vector<metrics::PathSummary> paths = ...;   // one per test step
//   ASSIGN_OR_RETURN(metrics::TreeStats s,
//                    metrics::ComputeTreeStats(paths, tree_internal_nodes, {.concepts_per_frame = M}));
//   ASSIGN_OR_RETURN(std::vector<double> imp,
//                    metrics::ConceptImportance(paths, 2 * M, {.concepts_per_frame = M}));
//
// Thread-safety: pure functions over their arguments.
#pragma once

#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::metrics {

// The features tested at the internal nodes of one decision path, root first
// (repeats allowed: a path may test a feature twice).
struct PathSummary {
  std::vector<int> features;
};

struct ConceptMapping {
  int concepts_per_frame = 0;  // 0: identity; M > 0: feature f → f mod M
};

struct TreeStats {
  int used_concepts = 0;     // UC
  int internal_nodes = 0;    // IN
  double mean_path_length = 0.0;  // APL
};

// `test_paths` non-empty; features >= 0; internal_nodes >= 0 and at least the
// longest path's length.
absl::StatusOr<TreeStats> ComputeTreeStats(const std::vector<PathSummary>& test_paths,
                                           int internal_nodes,
                                           const ConceptMapping& mapping = {});

// Per-concept importance, size num_features (mapping off) or
// concepts_per_frame (num_features must then be a multiple of it). Sums to the
// fraction of test steps with a non-empty path (1 when none is empty).
absl::StatusOr<std::vector<double>> ConceptImportance(const std::vector<PathSummary>& test_paths,
                                                      int num_features,
                                                      const ConceptMapping& mapping = {});

}  // namespace concepttree::metrics
