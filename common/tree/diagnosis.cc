#include "common/tree/diagnosis.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "absl/strings/str_cat.h"

namespace concepttree::tree {
namespace {

int SharedPrefix(const std::vector<int>& a, const std::vector<int>& b) {
  int n = 0;
  while (n < static_cast<int>(a.size()) && n < static_cast<int>(b.size()) && a[n] == b[n]) ++n;
  return n;
}

}  // namespace

absl::StatusOr<Diagnosis> Diagnose(const TreeModel& m, std::span<const double> row, std::string_view expected,
                                   bool history, int num_concepts) {
  if (auto s = m.CheckRow(row); !s.ok()) return s;
  const int expected_class = m.ClassIndex(expected);
  if (expected_class < 0)
    return absl::InvalidArgumentError(absl::StrCat("expected skill '", std::string(expected), "' is not a class of this tree"));
  Diagnosis d;
  d.expected_class = expected_class;
  d.error_path = m.Path(row);
  if (d.error_path.predicted_class == expected_class)
    return absl::FailedPreconditionError(
        absl::StrCat("the tree already predicts '", std::string(expected), "' for this input; nothing to diagnose"));
  std::vector<int> err_nodes;
  for (const auto& s : d.error_path.steps) err_nodes.push_back(s.node);
  err_nodes.push_back(d.error_path.leaf);

  // The nearest reachable leaf of the expected class: longest shared prefix, then fewest
  // edits, then the lowest node id (the scan order).
  int best_leaf = -1, best_lcp = -1;
  std::vector<int> best_nodes;
  std::vector<ConceptEdit> edits;
  for (int n = 0; n < m.num_nodes(); ++n) {
    if (!m.is_leaf(n) || m.LeafClass(n) != expected_class) continue;
    std::vector<int> nodes = NodePath(m, n);
    std::vector<ConceptEdit> needed;
    if (!EditsToReach(m, row, nodes, EditRule::kConceptValue, &needed)) continue;
    const int lcp = SharedPrefix(nodes, err_nodes);
    if (lcp > best_lcp || (lcp == best_lcp && needed.size() < edits.size())) {
      best_lcp = lcp;
      best_leaf = n;
      best_nodes = std::move(nodes);
      edits = std::move(needed);
    }
  }
  if (best_leaf < 0)
    return absl::NotFoundError(absl::StrCat("no leaf of the tree predicts '", std::string(expected),
                                            "'; an edit of the concepts cannot reach it"));
  d.target_leaf = best_leaf;
  d.target_path_nodes = best_nodes;
  d.shared_prefix = best_lcp;
  d.divergent_node = best_nodes[best_lcp - 1];
  const PathStep& step = d.error_path.steps[best_lcp - 1];
  d.feature = step.feature;
  d.feature_name = step.feature_name;
  d.concept_ref = ResolveFeature(step.feature, num_concepts, history);
  d.threshold = step.threshold;
  d.value = step.value;
  d.taken = step.branch;
  d.required = best_nodes[best_lcp] == m.children_left[d.divergent_node] ? Branch::kLeft : Branch::kRight;
  const Interval iv = PathInterval(m, best_nodes, d.feature);
  d.lower = iv.lower;
  d.upper = iv.upper;
  // The divergent feature leads the edits (the row is on its wrong side, so it is among them).
  std::stable_partition(edits.begin(), edits.end(), [&](const ConceptEdit& e) { return e.feature == d.feature; });
  d.edits = std::move(edits);
  d.single_edit = d.edits.size() == 1;
  d.suggested_value = d.edits.front().value;
  std::vector<double> edited(row.begin(), row.end());
  for (const ConceptEdit& e : d.edits) edited[e.feature] = e.value;
  if (m.Path(edited).leaf != d.target_leaf)
    return absl::InternalError(absl::StrCat("diagnosis: the suggested edits do not reach leaf ", d.target_leaf));
  return d;
}

absl::StatusOr<Intervention> Intervene(const TreeModel& m, std::span<const double> row,
                                       const std::vector<ConceptEdit>& edits) {
  if (auto s = m.CheckRow(row); !s.ok()) return s;
  Intervention iv;
  iv.edited_row.assign(row.begin(), row.end());
  for (const auto& e : edits) {
    if (e.feature < 0 || e.feature >= m.num_features())
      return absl::InvalidArgumentError(absl::StrCat("edit names feature ", e.feature, " but the tree has ",
                                                     m.num_features(), " features"));
    if (!std::isfinite(e.value))
      return absl::InvalidArgumentError(
          absl::StrCat("edit of '", m.feature_names[e.feature], "' has a non-finite value"));
    iv.edited_row[e.feature] = e.value;
  }
  iv.before = m.Path(row);
  iv.after = m.Path(iv.edited_row);
  return iv;
}

absl::StatusOr<std::vector<ConceptEdit>> ParseEdits(const TreeModel& m, const std::vector<std::string>& specs) {
  std::vector<ConceptEdit> out;
  for (const auto& spec : specs) {
    const size_t eq = spec.rfind('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size())
      return absl::InvalidArgumentError(absl::StrCat("edit '", spec, "' is not of the form concept=value"));
    const std::string name = spec.substr(0, eq);
    const std::string val = spec.substr(eq + 1);
    const int f = m.FeatureIndex(name);
    if (f < 0) return absl::InvalidArgumentError(absl::StrCat("edit '", spec, "': unknown concept '", name, "'"));
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(val.c_str(), &end);
    if (end != val.c_str() + val.size() || !std::isfinite(v))
      return absl::InvalidArgumentError(absl::StrCat("edit '", spec, "': '", val, "' is not a finite number"));
    out.push_back({f, v});
  }
  return out;
}

}  // namespace concepttree::tree
