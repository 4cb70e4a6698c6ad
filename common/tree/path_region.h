// The region of input space that reaches one leaf, and the concept edits that move a row into
// it: what diagnosis (diagnosis.h) and counterfactuals (counterfactual.h) are built on.
//
// A leaf's region is a box: along its root-to-leaf path each feature is constrained to an
// interval lower < x <= upper (the tree compares float32(x), tree_model.h, and so does this).
// A row enters the box by editing exactly the features it has outside their intervals.
//
//   std::vector<int> nodes = NodePath(model, leaf);
//   std::vector<ConceptEdit> edits;
//   if (EditsToReach(model, row, nodes, EditRule::kSmallestChange, &edits)) ...
//
// Thread-safety: pure functions.
#pragma once

#include <limits>
#include <span>
#include <vector>

#include "common/tree/tree_model.h"

namespace concepttree::tree {

struct ConceptEdit {
  int feature = 0;
  double value = 0;
};

struct Interval {
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  bool Contains(double v) const;  // as the tree compares: float32(v)
  bool Empty() const { return !(lower < upper); }
};

// Root-to-node list of node ids.
std::vector<int> NodePath(const TreeModel& model, int node);

// What the nodes of `path` (root .. leaf) allow `feature`.
Interval PathInterval(const TreeModel& model, const std::vector<int>& path, int feature);

enum class EditRule {
  // A concept's reading: 0 ("false") or 1 ("true") where the interval holds one (the one on
  // the side the value must move to first), else the middle of a bounded interval.
  kConceptValue,
  // The nearest value inside the interval: the smallest change that crosses the thresholds.
  kSmallestChange,
};

// A value inside `interval` for a feature now at `current` (outside it), by `rule`.
double ValueInside(const Interval& interval, double current, EditRule rule);

// The edits that put `row` on `path`: one per feature tested on it whose value lies outside
// its interval, in the order the path first tests them. False when the path's region is
// empty (contradictory thresholds), and then `edits` is unspecified.
bool EditsToReach(const TreeModel& model, std::span<const double> row, const std::vector<int>& path, EditRule rule,
                  std::vector<ConceptEdit>* edits);

}  // namespace concepttree::tree
