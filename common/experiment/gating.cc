#include "common/experiment/gating.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace concepttree::experiment {
namespace {

double SignalOf(const GatedDecision& d, GatingSignal s) { return s == GatingSignal::kMargin ? d.margin : d.confidence; }

}  // namespace

std::vector<GatingPoint> GatingCurve(const std::vector<GatedDecision>& decisions, GatingSignal signal) {
  std::vector<GatingPoint> curve;
  if (decisions.empty()) return curve;
  std::vector<std::pair<double, bool>> v;
  int errors = 0;
  for (const GatedDecision& d : decisions) {
    v.emplace_back(SignalOf(d, signal), d.wrong);
    errors += d.wrong;
  }
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size());
  curve.push_back({v.front().first, 0, 0});
  int sent = 0, caught = 0;
  for (size_t i = 0; i < v.size();) {
    const double value = v[i].first;
    if (!std::isfinite(value)) break;  // never sent
    for (; i < v.size() && v[i].first == value; ++i) ++sent, caught += v[i].second;
    curve.push_back({std::nextafter(value, std::numeric_limits<double>::infinity()), sent / n,
                     errors > 0 ? static_cast<double>(caught) / errors : 0.0});
  }
  return curve;
}

std::optional<GatingPoint> BoundCatching(const std::vector<GatedDecision>& decisions, GatingSignal signal,
                                         double target) {
  if (std::none_of(decisions.begin(), decisions.end(), [](const GatedDecision& d) { return d.wrong; }))
    return std::nullopt;
  for (const GatingPoint& p : GatingCurve(decisions, signal))
    if (p.caught >= target - 1e-12) return p;
  return std::nullopt;
}

double CaughtWhenSending(const std::vector<GatingPoint>& curve, double sent) {
  for (const GatingPoint& p : curve)
    if (p.sent >= sent - 1e-12) return p.caught;
  return curve.empty() ? 0.0 : curve.back().caught;
}

}  // namespace concepttree::experiment
