#include "common/tree/counterfactual.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace concepttree::tree {

absl::StatusOr<Counterfactual> FindCounterfactual(const TreeModel& m, std::span<const double> row,
                                                  std::string_view skill) {
  if (auto s = m.CheckRow(row); !s.ok()) return s;
  const int cls = m.ClassIndex(skill);
  if (cls < 0) return absl::InvalidArgumentError(absl::StrCat("skill '", std::string(skill), "' is not a class of this tree"));
  Counterfactual best;
  best.target_leaf = -1;
  std::vector<ConceptEdit> edits;
  for (int n = 0; n < m.num_nodes(); ++n) {
    if (!m.is_leaf(n) || m.LeafClass(n) != cls) continue;
    if (!EditsToReach(m, row, NodePath(m, n), EditRule::kSmallestChange, &edits)) continue;
    double change = 0;
    for (const ConceptEdit& e : edits) change += std::abs(e.value - row[e.feature]);
    const bool better = best.target_leaf < 0 || edits.size() < best.edits.size() ||
                        (edits.size() == best.edits.size() && change < best.total_change);
    if (!better) continue;
    best.target_leaf = n;
    best.edits = edits;
    best.total_change = change;
  }
  if (best.target_leaf < 0)
    return absl::NotFoundError(absl::StrCat("no leaf of the tree predicts '", std::string(skill),
                                            "': no edit of the concepts makes the tree choose it"));
  best.target_class = cls;
  std::vector<double> edited(row.begin(), row.end());
  for (const ConceptEdit& e : best.edits) {
    best.before.push_back(row[e.feature]);
    edited[e.feature] = e.value;
  }
  best.after = m.Path(edited);
  if (best.after.leaf != best.target_leaf)
    return absl::InternalError(absl::StrCat("counterfactual: the edits do not reach leaf ", best.target_leaf));
  return best;
}

}  // namespace concepttree::tree
