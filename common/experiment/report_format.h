// The formatting helpers that results.json (results_json.cc) and report.md (report.cc)
// share: mean ± std over seeds, lookups into the results, the paper's names and numbers.
// Internal to common/experiment.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/experiment/experiment.h"
#include "common/experiment/paper.h"
#include "common/metrics/episode_metrics.h"

namespace concepttree::experiment::report {

using nlohmann::json;

// Mean and population std over the finite per-seed values; nullopt when none is finite.
std::optional<metrics::MeanStd> MS(const PerSeed& v);
json MSJson(const PerSeed& v);
// null for NaN and infinities.
json Finite(double x);
json SeedsJson(const PerSeed& v);

std::string TaskName(const ExperimentResults& r, const std::string& id);
const TaskInfo* FindTask(const ExperimentResults& r, const std::string& id);
// The paper's name for our method rows.
std::string PaperMethodName(const std::string& m);
const MethodResult* FindMethod(const ExperimentResults& r, const std::string& task, const std::string& m, bool h);

// Best depth per λ (highest mean CR; ties: the shallower depth).
struct LambdaBest {
  double lambda = 0;
  int depth = 0;
  metrics::MeanStd cr;
};
std::vector<LambdaBest> BestDepths(const ExperimentResults& r, const std::string& task);

// "12.34 ± 5.67" (percent), "—" when absent.
std::string Pct(const std::optional<metrics::MeanStd>& s);
std::string Num(const std::optional<metrics::MeanStd>& s, int decimals = 2);
// " (12.34 ± 5.67)": the paper's value after ours; "" when the paper has none.
std::string PaperPct(const std::optional<PaperValue>& p);
std::string PaperNum(const PaperValue& p, int decimals = 2);
// "a / b = x.y%", "—" when b is 0.
std::string Frac(int a, int b);

// Uncertainty gating (report_gating.cc): report.md §4.1 and results.json's "gating".
void GatingSection(const ExperimentResults& r, std::string* out);
json GatingJson(const ExperimentResults& r);

}  // namespace concepttree::experiment::report
