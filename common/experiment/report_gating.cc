// report.md §4.1 and results.json "gating": uncertainty gating's curve (gating.h).
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/experiment/gating.h"
#include "common/experiment/report_format.h"

namespace concepttree::experiment::report {
namespace {

constexpr double kSentShares[] = {0.1, 0.2, 0.3, 0.5};

std::string Signal(const std::vector<GatedDecision>& d, GatingSignal s) {
  const std::vector<GatingPoint> curve = GatingCurve(d, s);
  std::string cells;
  for (double sent : kSentShares) absl::StrAppendFormat(&cells, " %.0f %% |", 100 * CaughtWhenSending(curve, sent));
  const std::optional<GatingPoint> p = BoundCatching(d, s, 0.9);
  absl::StrAppend(&cells, p ? absl::StrFormat(" %.4g (sends %.0f %%) |", p->bound, 100 * p->sent) : std::string(" — |"));
  return cells;
}

}  // namespace

void GatingSection(const ExperimentResults& r, std::string* out) {
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  add("### 4.1 Uncertainty gating");
  add("");
  add("If every ConceptTree test decision (main depth, all seeds pooled) whose signal is below a bound went to the "
      "operator instead of the arm (the gateway's `RunEpisodeRequest.gate`, `ctree episode run --gate-margin M "
      "--gate-confidence C`): the share of the wrong decisions the operator would see when sending 10 / 20 / 30 / 50 "
      "% of all decisions, and the bound that catches 90 % of them. Margin: the smallest |value − threshold| on the "
      "path; confidence: the smallest max(c, 1 − c) of the path's concept values.");
  add("");
  add("| Task | H | decisions | wrong | signal | caught @10 % | @20 % | @30 % | @50 % | bound catching 90 % |");
  add("|---|---|---|---|---|---|---|---|---|---|");
  for (const GatingResult& g : r.gating) {
    int wrong = 0;
    for (const GatedDecision& d : g.decisions) wrong += d.wrong;
    const std::string head = absl::StrCat("| ", TaskName(r, g.task), " | ", g.history ? "yes" : "no", " | ",
                                          g.decisions.size(), " | ", wrong, " |");
    add(head + " margin |" + Signal(g.decisions, GatingSignal::kMargin));
    add(head + " confidence |" + Signal(g.decisions, GatingSignal::kConfidence));
  }
  add("");
}

json GatingJson(const ExperimentResults& r) {
  json rows = json::array();
  for (const GatingResult& g : r.gating) {
    int wrong = 0;
    for (const GatedDecision& d : g.decisions) wrong += d.wrong;
    json row = {{"task", g.task}, {"history", g.history}, {"decisions", g.decisions.size()}, {"wrong", wrong}};
    for (GatingSignal s : {GatingSignal::kMargin, GatingSignal::kConfidence}) {
      json curve = json::array();
      for (const GatingPoint& p : GatingCurve(g.decisions, s)) curve.push_back({Finite(p.bound), p.sent, p.caught});
      const std::optional<GatingPoint> p90 = BoundCatching(g.decisions, s, 0.9);
      row[s == GatingSignal::kMargin ? "margin" : "confidence"] = {
          {"curve_bound_sent_caught", curve},
          {"bound_catching_90", p90 ? json({{"bound", p90->bound}, {"sent", p90->sent}}) : json(nullptr)}};
    }
    rows.push_back(row);
  }
  return rows;
}

}  // namespace concepttree::experiment::report
