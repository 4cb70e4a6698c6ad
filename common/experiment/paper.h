// The paper's published numbers (concepttree-paper.tex), to print beside ours.
//
//   std::optional<PaperValue> v = PaperMainResult("ConceptTree", /*history=*/true, "heat-bread");
//   // v->mean == 84.57, v->std == 4.64 (percent)
//
// Tables: Table 1 "Completion rate comparison on four tasks" (Sec. 4.2), Table "Skill-aware
// loss weight ablation under the history input setting" (App. C), Table "Interpretability
// statistics for ConceptTree and the sparse linear classifier" (App. G). The ablation and
// concept-importance figures of the paper carry no numbers in the source.
//
// Thread-safety: immutable tables.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace concepttree::experiment {

struct PaperValue {
  double mean = 0;
  double std = 0;
  int depth = 0;  // the best depth (skill-loss ablation only)
};

// Methods in Table 1's order: "VLM Policy", "Label-free CBM", "VLG-CBM", "ConceptSLC",
// "ConceptTree". Tasks by id ("fruits-snacks", ...). CR in percent.
const std::vector<std::string>& PaperMethods();
std::optional<PaperValue> PaperMainResult(std::string_view method, bool history, std::string_view task);

// Skill-loss ablation (with history): CR in percent and the best depth in [4, 10].
std::optional<PaperValue> PaperSkillLossResult(double lambda, std::string_view task);

// Interpretability table (depth 7): tree UC / IN / APL, linear UC / NZW / CPS.
struct PaperInterpretability {
  PaperValue tree_uc, tree_in, tree_apl;
  PaperValue linear_uc, linear_nzw, linear_cps;
};
std::optional<PaperInterpretability> PaperInterpretabilityFor(std::string_view task);

}  // namespace concepttree::experiment
