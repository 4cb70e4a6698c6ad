// A trained decision tree as flat parallel arrays, and fast inference on it.
//
//   ASSIGN_OR_RETURN(TreeModel model, FitDecisionTree(data, options));
//   int cls = model.Predict(row);                 // index into model.classes
//   DecisionPath path = model.Path(row);          // node / feature / threshold / branch
//
// Node ids follow scikit-learn's order (depth-first pre-order, left child first), so
// node k here is node k of `sklearn.tree.DecisionTreeClassifier.tree_`.
// A sample goes left at node k when `float(x[feature[k]]) <= threshold[k]`: inputs are
// rounded to float32 first, exactly as scikit-learn does.
//
// Thread-safety: a const TreeModel is safe to share between threads.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace concepttree::tree {

inline constexpr int kLeaf = -1;          // children_left / children_right at a leaf
inline constexpr int kUndefinedFeature = -2;  // feature at a leaf (sklearn's TREE_UNDEFINED)

enum class Branch { kLeft, kRight };  // left: value <= threshold ("false" for a concept)

// One internal node visited by a sample.
struct PathStep {
  int node = 0;
  int feature = 0;
  std::string feature_name;
  double threshold = 0;
  double value = 0;  // the sample's value, rounded to float32 as the comparison sees it
  Branch branch = Branch::kLeft;
};

struct DecisionPath {
  std::vector<PathStep> steps;  // root first
  int leaf = 0;
  int predicted_class = 0;
  // Smallest |value - threshold| along the path: how close the decision came to flipping.
  double min_margin = 0;
};

struct TreeModel {
  // Per node (all of length num_nodes()).
  std::vector<int> children_left;
  std::vector<int> children_right;
  std::vector<int> feature;
  std::vector<double> threshold;
  std::vector<double> impurity;
  std::vector<int64_t> n_node_samples;
  std::vector<double> weighted_n_node_samples;
  std::vector<double> value;  // num_nodes x num_classes, weighted class sums (sklearn 1.2)

  std::vector<std::string> classes;        // sorted, as sklearn's classes_
  std::vector<std::string> feature_names;  // one per input column

  int num_nodes() const { return static_cast<int>(feature.size()); }
  int num_classes() const { return static_cast<int>(classes.size()); }
  int num_features() const { return static_cast<int>(feature_names.size()); }
  bool is_leaf(int node) const { return children_left[node] == kLeaf; }
  int max_depth() const;
  int num_leaves() const;
  int num_internal_nodes() const { return num_nodes() - num_leaves(); }

  // Inference. `row` must have num_features() values (checked by Validate* callers;
  // these hot-path functions do not check).
  int Apply(std::span<const double> row) const;
  int Predict(std::span<const double> row) const;  // argmax of the leaf value, lowest index on ties
  std::vector<double> PredictProba(std::span<const double> row) const;
  DecisionPath Path(std::span<const double> row) const;

  // Leaf class = argmax of its value row.
  int LeafClass(int node) const;
  // Index of a class name, or -1.
  int ClassIndex(std::string_view name) const;
  int FeatureIndex(std::string_view name) const;

  absl::Status CheckRow(std::span<const double> row) const;
  // Structural consistency (array lengths, child ids, features in range). Used after
  // loading a model file so that a corrupt file never reaches inference.
  absl::Status Validate() const;
};

}  // namespace concepttree::tree
