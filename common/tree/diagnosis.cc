#include "common/tree/diagnosis.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "absl/strings/str_cat.h"

namespace concepttree::tree {

std::vector<int> NodePath(const TreeModel& m, int node) {
  std::vector<int> parent(m.num_nodes(), -1);
  for (int n = 0; n < m.num_nodes(); ++n)
    if (!m.is_leaf(n)) parent[m.children_left[n]] = parent[m.children_right[n]] = n;
  std::vector<int> path;
  for (int n = node; n >= 0; n = parent[n]) path.push_back(n);
  return {path.rbegin(), path.rend()};
}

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

  int best_leaf = -1, best_lcp = -1;
  std::vector<int> best_nodes;
  for (int n = 0; n < m.num_nodes(); ++n) {
    if (!m.is_leaf(n) || m.LeafClass(n) != expected_class) continue;
    std::vector<int> nodes = NodePath(m, n);
    int lcp = 0;
    while (lcp < static_cast<int>(nodes.size()) && lcp < static_cast<int>(err_nodes.size()) &&
           nodes[lcp] == err_nodes[lcp])
      ++lcp;
    if (lcp > best_lcp) {
      best_lcp = lcp;
      best_leaf = n;
      best_nodes = std::move(nodes);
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
  // Concepts live in (0, 1): "false" is 0 and "true" is 1 when the threshold allows it.
  if (d.required == Branch::kLeft) {
    d.suggested_value = d.threshold >= 0.0 ? 0.0 : d.threshold - std::abs(d.threshold) * 1e-3 - 1e-3;
  } else {
    d.suggested_value = d.threshold < 1.0 ? 1.0 : d.threshold + std::abs(d.threshold) * 1e-3 + 1e-3;
  }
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
