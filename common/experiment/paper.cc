#include "common/experiment/paper.h"

#include <array>
#include <cmath>

namespace concepttree::experiment {
namespace {

constexpr std::array<std::string_view, 4> kTasks = {"fruits-snacks", "heat-bread", "cola", "coffee"};

int TaskIndex(std::string_view task) {
  for (size_t i = 0; i < kTasks.size(); ++i)
    if (kTasks[i] == task) return static_cast<int>(i);
  return -1;
}

struct MainRow {
  std::string_view method;
  bool history;
  std::array<PaperValue, 4> values;
};

// Table 1 (tbl.main_results).
const std::array<MainRow, 10> kMain = {{
    {"VLM Policy", false, {{{42.50, 1.24}, {40.00, 1.75}, {21.33, 0.93}, {5.09, 2.37}}}},
    {"Label-free CBM", false, {{{7.22, 2.06}, {6.29, 1.28}, {15.11, 2.79}, {9.82, 3.77}}}},
    {"VLG-CBM", false, {{{63.89, 2.60}, {15.43, 6.34}, {13.56, 1.45}, {13.82, 4.91}}}},
    {"ConceptSLC", false, {{{85.71, 0.00}, {29.71, 1.40}, {69.78, 2.47}, {14.55, 6.50}}}},
    {"ConceptTree", false, {{{95.56, 2.54}, {35.71, 7.00}, {78.44, 5.60}, {22.55, 14.48}}}},
    {"VLM Policy", true, {{{43.06, 2.78}, {68.00, 2.39}, {19.56, 0.99}, {5.45, 2.23}}}},
    {"Label-free CBM", true, {{{34.44, 9.29}, {11.71, 3.56}, {35.78, 4.11}, {13.45, 3.04}}}},
    {"VLG-CBM", true, {{{56.39, 17.22}, {28.86, 3.26}, {24.67, 5.63}, {17.09, 4.19}}}},
    {"ConceptSLC", true, {{{100.00, 0.00}, {79.71, 3.88}, {87.33, 2.18}, {18.18, 6.08}}}},
    {"ConceptTree", true, {{{94.92, 6.22}, {84.57, 4.64}, {95.11, 4.48}, {37.09, 17.36}}}},
}};

struct SkillRow {
  double lambda;
  std::array<PaperValue, 4> values;
};

// App. C (tbl.skillw_ablation).
const std::array<SkillRow, 6> kSkill = {{
    {0.0, {{{95.56, 5.54, 4}, {78.00, 2.84, 4}, {90.00, 0.00, 7}, {44.00, 12.35, 10}}}},
    {0.05, {{{97.14, 2.54, 4}, {76.86, 1.40, 5}, {95.33, 3.17, 7}, {58.91, 10.45, 10}}}},
    {0.1, {{{94.92, 6.22, 4}, {84.57, 4.64, 5}, {95.11, 4.48, 4}, {58.55, 6.34, 10}}}},
    {0.2, {{{100.00, 0.00, 4}, {80.57, 10.29, 5}, {90.44, 4.61, 6}, {70.91, 11.33, 10}}}},
    {0.5, {{{96.83, 4.38, 4}, {78.29, 17.94, 4}, {73.78, 5.10, 8}, {66.55, 14.25, 10}}}},
    {1.0, {{{92.38, 4.86, 4}, {74.00, 14.04, 4}, {75.11, 4.13, 8}, {80.36, 5.06, 10}}}},
}};

// App. G (tbl.tree_linear_interpretability).
const std::array<PaperInterpretability, 4> kInterp = {{
    {{5.40, 0.49}, {8.00, 0.00}, {3.23, 0.02}, {16.0, 0.0}, {143.0, 2.2}, {15.7, 0.2}},
    {{5.60, 1.02}, {12.60, 1.36}, {3.81, 0.19}, {11.0, 0.0}, {95.6, 1.9}, {19.0, 0.4}},
    {{8.40, 1.36}, {17.60, 0.49}, {4.09, 0.09}, {14.0, 0.0}, {119.2, 1.5}, {17.3, 0.2}},
    {{14.00, 1.10}, {55.40, 4.50}, {5.84, 0.09}, {13.4, 0.8}, {152.2, 7.2}, {18.7, 0.9}},
}};

}  // namespace

const std::vector<std::string>& PaperMethods() {
  static const std::vector<std::string> m = {"VLM Policy", "Label-free CBM", "VLG-CBM", "ConceptSLC", "ConceptTree"};
  return m;
}

std::optional<PaperValue> PaperMainResult(std::string_view method, bool history, std::string_view task) {
  const int t = TaskIndex(task);
  if (t < 0) return std::nullopt;
  for (const MainRow& r : kMain)
    if (r.method == method && r.history == history) return r.values[t];
  return std::nullopt;
}

std::optional<PaperValue> PaperSkillLossResult(double lambda, std::string_view task) {
  const int t = TaskIndex(task);
  if (t < 0) return std::nullopt;
  for (const SkillRow& r : kSkill)
    if (std::abs(r.lambda - lambda) < 1e-9) return r.values[t];
  return std::nullopt;
}

std::optional<PaperInterpretability> PaperInterpretabilityFor(std::string_view task) {
  const int t = TaskIndex(task);
  if (t < 0) return std::nullopt;
  return kInterp[t];
}

}  // namespace concepttree::experiment
