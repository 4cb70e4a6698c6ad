// Uncertainty gating's curve (issue 14 item 3): how many of ConceptTree's wrong test decisions
// an operator would see if every decision below a bound went to them instead of the arm. Two
// signals, as the gateway's gate reads them (RunEpisodeRequest.gate): the path margin (the
// smallest |value - threshold| on the path; a path without tests never goes) and the path
// confidence (the smallest max(c, 1 - c) over the path's concept values). A decision is sent
// when its signal is strictly below the bound.
//
//   std::vector<GatingPoint> curve = GatingCurve(decisions, GatingSignal::kMargin);
//   std::optional<GatingPoint> p = BoundCatching(decisions, GatingSignal::kMargin, 0.9);
//
// Thread-safety: pure functions.
#pragma once

#include <optional>
#include <string>
#include <tuple>
#include <vector>

namespace concepttree::experiment {

struct GatedDecision {
  double margin = 0;      // +inf for a path without tests
  double confidence = 1;
  bool wrong = false;
};

// ConceptTree's test decisions of one task (main depth), all seeds pooled.
struct GatingResult {
  std::string task{};
  bool history = false;
  auto Key() const { return std::tie(task, history); }
  std::vector<GatedDecision> decisions{};
};

enum class GatingSignal { kMargin, kConfidence };

struct GatingPoint {
  double bound = 0;   // decisions with signal < bound go to the operator
  double sent = 0;    // share of all decisions sent
  double caught = 0;  // share of the wrong decisions sent
};

// One point per distinct signal value (the bound just above it), sent ascending, starting at
// (0, 0). Empty input: empty curve.
std::vector<GatingPoint> GatingCurve(const std::vector<GatedDecision>& decisions, GatingSignal signal);

// The smallest bound whose caught share reaches `target`; nullopt without wrong decisions or
// when no finite bound does (errors on paths without tests).
std::optional<GatingPoint> BoundCatching(const std::vector<GatedDecision>& decisions, GatingSignal signal,
                                         double target);

// The curve's caught share at the first point that sends at least `sent` of the decisions.
double CaughtWhenSending(const std::vector<GatingPoint>& curve, double sent);

}  // namespace concepttree::experiment
