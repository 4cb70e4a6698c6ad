#include "common/experiment/report_format.h"

#include <cmath>
#include <map>

#include "absl/strings/str_format.h"

namespace concepttree::experiment::report {

std::optional<metrics::MeanStd> MS(const PerSeed& v) {
  std::vector<double> f;
  for (double x : v)
    if (std::isfinite(x)) f.push_back(x);
  auto r = metrics::ComputeMeanStd(f);
  if (!r.ok()) return std::nullopt;
  return *r;
}

json MSJson(const PerSeed& v) {
  auto s = MS(v);
  if (!s) return nullptr;
  return json{{"mean", s->mean}, {"std", s->std}};
}

json Finite(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json SeedsJson(const PerSeed& v) {
  json a = json::array();
  for (double x : v) a.push_back(Finite(x));
  return a;
}

std::string TaskName(const ExperimentResults& r, const std::string& id) {
  for (const auto& t : r.tasks)
    if (t.id == id) return t.name;
  return id;
}

const TaskInfo* FindTask(const ExperimentResults& r, const std::string& id) {
  for (const auto& t : r.tasks)
    if (t.id == id) return &t;
  return nullptr;
}

std::string PaperMethodName(const std::string& m) {
  if (m == kLabelFreeCbm) return "Label-free CBM";
  if (m == kVlgCbm) return "VLG-CBM";
  return m;
}

const MethodResult* FindMethod(const ExperimentResults& r, const std::string& task, const std::string& m, bool h) {
  for (const auto& x : r.methods)
    if (x.task == task && x.method == m && x.history == h) return &x;
  return nullptr;
}

std::vector<LambdaBest> BestDepths(const ExperimentResults& r, const std::string& task) {
  std::map<double, LambdaBest> best;
  for (const auto& p : r.lambda) {
    if (p.task != task) continue;
    auto s = MS(p.cr);
    if (!s) continue;
    auto it = best.find(p.lambda);
    if (it == best.end() || s->mean > it->second.cr.mean + 1e-12 ||
        (std::abs(s->mean - it->second.cr.mean) <= 1e-12 && p.depth < it->second.depth))
      best[p.lambda] = {p.lambda, p.depth, *s};
  }
  std::vector<LambdaBest> out;
  for (auto& [l, b] : best) out.push_back(b);
  return out;
}

std::string Pct(const std::optional<metrics::MeanStd>& s) {
  if (!s) return "—";
  return absl::StrFormat("%.2f ± %.2f", 100 * s->mean, 100 * s->std);
}
std::string Num(const std::optional<metrics::MeanStd>& s, int decimals) {
  if (!s) return "—";
  return absl::StrFormat("%.*f ± %.*f", decimals, s->mean, decimals, s->std);
}
std::string PaperPct(const std::optional<PaperValue>& p) {
  if (!p) return "";
  return absl::StrFormat(" (%.2f ± %.2f)", p->mean, p->std);
}
std::string PaperNum(const PaperValue& p, int decimals) {
  return absl::StrFormat(" (%.*f ± %.*f)", decimals, p.mean, decimals, p.std);
}
std::string Frac(int a, int b) {
  if (b <= 0) return "—";
  return absl::StrFormat("%d / %d = %.1f%%", a, b, 100.0 * a / b);
}


}  // namespace concepttree::experiment::report
