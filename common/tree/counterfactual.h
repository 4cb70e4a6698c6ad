// Counterfactuals: what would have to be true of the scene for the tree to choose another
// skill. For a row and a skill, the smallest set of concept edits that makes the tree choose
// that skill — fewest concepts first, then the smallest total change (sum of |new − old|),
// then the lowest leaf id — exact over the tree's leaves: each leaf's region is a box
// (path_region.h), the cheapest way into a box moves each feature that is outside its
// interval to the interval's nearest point, and every leaf of the skill is tried.
//
//   ASSIGN_OR_RETURN(Counterfactual cf, FindCounterfactual(model, row, "close(microwave)"));
//   // cf.edits: e.g. {bread_inside_microwave: 0.31 → 0.5347}; cf.after.leaf == cf.target_leaf
//
// The values sit just across the thresholds (the smallest change): they say how far the
// concept layer's reading was from another decision, not a reading to type in.
//
// Thread-safety: pure functions.
#pragma once

#include <span>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/path_region.h"
#include "common/tree/tree_model.h"

namespace concepttree::tree {

struct Counterfactual {
  int target_class = 0;
  int target_leaf = 0;
  std::vector<ConceptEdit> edits;  // in the order the target path tests them; empty: already chosen
  std::vector<double> before;      // the row's value of each edited feature
  double total_change = 0;         // sum of |edit.value - before|
  DecisionPath after;              // the edited row's path (its leaf is target_leaf)
};

// InvalidArgument for a bad row or a skill that is not a class of the tree; NotFound when no
// leaf predicts the skill.
absl::StatusOr<Counterfactual> FindCounterfactual(const TreeModel& model, std::span<const double> row,
                                                  std::string_view skill);

}  // namespace concepttree::tree
