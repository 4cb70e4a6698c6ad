// CART decision-tree learner, node for node identical to scikit-learn 1.2.1's
// `DecisionTreeClassifier(splitter="best", max_features=None)`.
//
//   TreeOptions opt;                       // entropy, balanced, max_depth 7, seed 0
//   ASSIGN_OR_RETURN(TreeModel m, FitDecisionTree(rows, labels, names, opt));
//
// "Identical" means the same children, features, thresholds (bit for bit), impurities,
// sample counts and values as sklearn for the same data and random_state, ties
// included. That requires sklearn's floating-point order, not only its formulas:
// inputs are rounded to float32; features are visited in sklearn's Fisher–Yates order
// driven by its xorshift generator seeded from MT19937; samples inside a node are
// ordered by the same introsort (median-of-three, 3-way partition, heapsort fallback)
// and the same in-place partition; the criterion accumulates class weights in the same
// direction. See ../shared/REFERENCES.md and docs/TREE.md.
//
// Thread-safety: FitDecisionTree is reentrant (no shared state).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/tree_model.h"

namespace concepttree::tree {

enum class Criterion { kEntropy, kGini };
enum class ClassWeight { kNone, kBalanced };

struct TreeOptions {
  Criterion criterion = Criterion::kEntropy;
  ClassWeight class_weight = ClassWeight::kBalanced;
  int max_depth = 7;          // <= 0: unlimited (sklearn's None)
  int min_samples_split = 2;
  int min_samples_leaf = 1;
  uint32_t random_state = 0;  // sklearn's integer random_state
};

// Row-major feature matrix (num_rows x num_features) with one label per row.
struct TrainingSet {
  std::vector<double> values;
  std::vector<std::string> labels;
  std::vector<std::string> feature_names;
  int64_t num_rows() const { return static_cast<int64_t>(labels.size()); }
  int num_features() const { return static_cast<int>(feature_names.size()); }
};

absl::StatusOr<TreeModel> FitDecisionTree(const TrainingSet& data, const TreeOptions& options);

// The first number sklearn's splitter draws: RandomState(seed).randint(0, 0x7FFFFFFF).
uint32_t SklearnSplitterSeed(uint32_t random_state);

std::string CriterionName(Criterion c);
std::string ClassWeightName(ClassWeight w);
absl::StatusOr<Criterion> ParseCriterion(std::string_view s);
absl::StatusOr<ClassWeight> ParseClassWeight(std::string_view s);

}  // namespace concepttree::tree
