#include "common/tree/path_region.h"

#include <algorithm>
#include <cmath>

namespace concepttree::tree {
namespace {

constexpr float kFloatInf = std::numeric_limits<float>::infinity();

// The largest float32 at or below `x`, and the smallest float32 above `x`.
double FloatAtOrBelow(double x) {
  float f = static_cast<float>(x);
  if (f > x) f = std::nextafter(f, -kFloatInf);
  return f;
}
double FloatAbove(double x) {
  float f = static_cast<float>(x);
  if (f <= x) f = std::nextafter(f, kFloatInf);
  return f;
}

}  // namespace

bool Interval::Contains(double v) const {
  const double f = static_cast<float>(v);
  return f > lower && f <= upper;
}

std::vector<int> NodePath(const TreeModel& m, int node) {
  std::vector<int> parent(m.num_nodes(), -1);
  for (int n = 0; n < m.num_nodes(); ++n)
    if (!m.is_leaf(n)) parent[m.children_left[n]] = parent[m.children_right[n]] = n;
  std::vector<int> path;
  for (int n = node; n >= 0; n = parent[n]) path.push_back(n);
  return {path.rbegin(), path.rend()};
}

Interval PathInterval(const TreeModel& m, const std::vector<int>& path, int feature) {
  Interval iv;
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const int n = path[i];
    if (m.feature[n] != feature) continue;
    if (path[i + 1] == m.children_left[n]) iv.upper = std::min(iv.upper, m.threshold[n]);
    else iv.lower = std::max(iv.lower, m.threshold[n]);
  }
  return iv;
}

double ValueInside(const Interval& iv, double current, EditRule rule) {
  const bool must_fall = current > iv.upper;
  if (rule == EditRule::kSmallestChange) return must_fall ? FloatAtOrBelow(iv.upper) : FloatAbove(iv.lower);
  const double towards = must_fall ? 0.0 : 1.0;
  for (double c : {towards, 1.0 - towards})
    if (iv.Contains(c)) return c;
  if (std::isfinite(iv.lower) && std::isfinite(iv.upper)) {
    const double mid = iv.lower + (iv.upper - iv.lower) / 2;
    return iv.Contains(mid) ? mid : FloatAtOrBelow(iv.upper);  // a float32-narrow interval
  }
  if (std::isfinite(iv.upper)) return iv.upper - std::max(std::abs(iv.upper) * 1e-3, 1e-3);
  return iv.lower + std::max(std::abs(iv.lower) * 1e-3, 1e-3);
}

bool EditsToReach(const TreeModel& m, std::span<const double> row, const std::vector<int>& path, EditRule rule,
                  std::vector<ConceptEdit>* edits) {
  edits->clear();
  std::vector<int> seen;
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const int f = m.feature[path[i]];
    if (std::find(seen.begin(), seen.end(), f) != seen.end()) continue;
    seen.push_back(f);
    const Interval iv = PathInterval(m, path, f);
    if (iv.Empty()) return false;
    if (!iv.Contains(row[f])) edits->push_back({f, ValueInside(iv, row[f], rule)});
  }
  return true;
}

}  // namespace concepttree::tree
