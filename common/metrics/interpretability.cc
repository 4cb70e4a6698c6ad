#include "common/metrics/interpretability.h"

#include <algorithm>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::metrics {
namespace {

absl::Status CheckPaths(const std::vector<PathSummary>& paths, const ConceptMapping& mapping,
                        int num_features /* -1: unbounded */) {
  if (paths.empty()) return absl::InvalidArgumentError("no test decision paths");
  if (mapping.concepts_per_frame < 0) {
    return absl::InvalidArgumentError(absl::StrCat("concepts_per_frame must be >= 0, got ",
                                                   mapping.concepts_per_frame));
  }
  for (size_t i = 0; i < paths.size(); ++i) {
    for (size_t j = 0; j < paths[i].features.size(); ++j) {
      const int f = paths[i].features[j];
      if (f < 0 || (num_features >= 0 && f >= num_features)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "path ", i, " node ", j, " tests feature ", f,
            num_features >= 0 ? absl::StrCat(", not in [0, ", num_features, ")")
                              : std::string(", which is negative")));
      }
    }
  }
  return absl::OkStatus();
}

int MapFeature(int f, const ConceptMapping& m) {
  return m.concepts_per_frame > 0 ? f % m.concepts_per_frame : f;
}

}  // namespace

absl::StatusOr<TreeStats> ComputeTreeStats(const std::vector<PathSummary>& test_paths,
                                           int internal_nodes, const ConceptMapping& mapping) {
  RETURN_IF_ERROR(CheckPaths(test_paths, mapping, -1));
  if (internal_nodes < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("internal_nodes must be >= 0, got ", internal_nodes));
  }
  TreeStats s;
  s.internal_nodes = internal_nodes;
  std::set<int> used;
  size_t total_len = 0, longest = 0;
  for (const PathSummary& p : test_paths) {
    for (int f : p.features) used.insert(MapFeature(f, mapping));
    total_len += p.features.size();
    longest = std::max(longest, p.features.size());
  }
  if (longest > static_cast<size_t>(internal_nodes)) {
    return absl::InvalidArgumentError(absl::StrCat("a path has ", longest,
                                                   " internal nodes but the tree has only ",
                                                   internal_nodes));
  }
  s.used_concepts = static_cast<int>(used.size());
  s.mean_path_length = static_cast<double>(total_len) / static_cast<double>(test_paths.size());
  return s;
}

absl::StatusOr<std::vector<double>> ConceptImportance(const std::vector<PathSummary>& test_paths,
                                                      int num_features,
                                                      const ConceptMapping& mapping) {
  if (num_features <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("num_features must be > 0, got ", num_features));
  }
  RETURN_IF_ERROR(CheckPaths(test_paths, mapping, num_features));
  if (mapping.concepts_per_frame > 0 && num_features % mapping.concepts_per_frame != 0) {
    return absl::InvalidArgumentError(absl::StrCat("num_features = ", num_features,
                                                   " is not a multiple of concepts_per_frame = ",
                                                   mapping.concepts_per_frame));
  }
  const int out_size = mapping.concepts_per_frame > 0 ? mapping.concepts_per_frame : num_features;
  std::vector<double> importance(out_size, 0.0);
  for (const PathSummary& p : test_paths) {
    if (p.features.empty()) continue;
    const double w = 1.0 / static_cast<double>(p.features.size());
    for (int f : p.features) importance[MapFeature(f, mapping)] += w;
  }
  for (double& v : importance) v /= static_cast<double>(test_paths.size());
  return importance;
}

}  // namespace concepttree::metrics
