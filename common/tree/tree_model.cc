#include "common/tree/tree_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace concepttree::tree {

int TreeModel::max_depth() const {
  if (feature.empty()) return 0;
  std::vector<int> depth(feature.size(), 0);
  int best = 0;
  for (int n = 0; n < num_nodes(); ++n) {  // pre-order: parents precede children
    best = std::max(best, depth[n]);
    if (!is_leaf(n)) {
      depth[children_left[n]] = depth[n] + 1;
      depth[children_right[n]] = depth[n] + 1;
    }
  }
  return best;
}

int TreeModel::num_leaves() const {
  return static_cast<int>(std::count(children_left.begin(), children_left.end(), kLeaf));
}

int TreeModel::Apply(std::span<const double> row) const {
  int node = 0;
  while (children_left[node] != kLeaf) {
    const float x = static_cast<float>(row[feature[node]]);
    node = (x <= threshold[node]) ? children_left[node] : children_right[node];
  }
  return node;
}

int TreeModel::LeafClass(int node) const {
  const double* v = &value[static_cast<size_t>(node) * classes.size()];
  return static_cast<int>(std::max_element(v, v + classes.size()) - v);
}

int TreeModel::Predict(std::span<const double> row) const { return LeafClass(Apply(row)); }

std::vector<double> TreeModel::PredictProba(std::span<const double> row) const {
  const int leaf = Apply(row);
  std::vector<double> p(value.begin() + static_cast<long>(leaf) * num_classes(),
                        value.begin() + static_cast<long>(leaf + 1) * num_classes());
  double sum = 0;
  for (double v : p) sum += v;
  if (sum == 0) sum = 1;
  for (double& v : p) v /= sum;
  return p;
}

DecisionPath TreeModel::Path(std::span<const double> row) const {
  DecisionPath path;
  path.min_margin = std::numeric_limits<double>::infinity();
  int node = 0;
  while (children_left[node] != kLeaf) {
    PathStep step;
    step.node = node;
    step.feature = feature[node];
    step.feature_name = feature_names[feature[node]];
    step.threshold = threshold[node];
    const float x = static_cast<float>(row[feature[node]]);
    step.value = x;
    step.branch = (x <= threshold[node]) ? Branch::kLeft : Branch::kRight;
    path.min_margin = std::min(path.min_margin, std::abs(step.value - step.threshold));
    node = step.branch == Branch::kLeft ? children_left[node] : children_right[node];
    path.steps.push_back(std::move(step));
  }
  path.leaf = node;
  path.predicted_class = LeafClass(node);
  return path;
}

int TreeModel::ClassIndex(std::string_view name) const {
  for (int i = 0; i < num_classes(); ++i)
    if (classes[i] == name) return i;
  return -1;
}

int TreeModel::FeatureIndex(std::string_view name) const {
  for (int i = 0; i < num_features(); ++i)
    if (feature_names[i] == name) return i;
  return -1;
}

absl::Status TreeModel::CheckRow(std::span<const double> row) const {
  if (static_cast<int>(row.size()) != num_features())
    return absl::InvalidArgumentError(absl::StrCat("input has ", row.size(),
                                                   " values but the tree expects ", num_features()));
  for (size_t i = 0; i < row.size(); ++i)
    if (std::isnan(row[i]))
      return absl::InvalidArgumentError(
          absl::StrCat("input value for '", feature_names[i], "' (column ", i, ") is NaN"));
  return absl::OkStatus();
}

absl::Status TreeModel::Validate() const {
  const size_t n = feature.size();
  if (n == 0) return absl::InvalidArgumentError("tree has no nodes");
  if (children_left.size() != n || children_right.size() != n || threshold.size() != n ||
      impurity.size() != n || n_node_samples.size() != n || weighted_n_node_samples.size() != n)
    return absl::InvalidArgumentError("tree node arrays have different lengths");
  if (classes.empty()) return absl::InvalidArgumentError("tree has no classes");
  if (value.size() != n * classes.size())
    return absl::InvalidArgumentError(absl::StrCat("tree value array has ", value.size(),
                                                   " entries, expected ", n * classes.size()));
  for (size_t k = 0; k < n; ++k) {
    const int l = children_left[k], r = children_right[k];
    if ((l == kLeaf) != (r == kLeaf))
      return absl::InvalidArgumentError(absl::StrCat("node ", k, " has exactly one child"));
    if (l == kLeaf) continue;
    // Pre-order: children come after their parent, which also rules out cycles.
    if (l <= static_cast<int>(k) || r <= static_cast<int>(k) || l >= static_cast<int>(n) ||
        r >= static_cast<int>(n))
      return absl::InvalidArgumentError(absl::StrCat("node ", k, " has invalid children ", l, ", ", r));
    if (feature[k] < 0 || feature[k] >= num_features())
      return absl::InvalidArgumentError(absl::StrCat("node ", k, " splits on feature ", feature[k],
                                                     " but there are ", num_features(), " features"));
  }
  return absl::OkStatus();
}

}  // namespace concepttree::tree
