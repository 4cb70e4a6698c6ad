#include "common/vlm/label_prompt.h"

#include "absl/strings/str_cat.h"

namespace concepttree::vlm {

LabelPrompt BuildLabelPrompt(const std::vector<ConceptQuestion>& concepts) {
  LabelPrompt p;
  p.system =
      "You label images from a robot's side camera. For each concept you are given, decide "
      "whether it holds in the image: 1 if it clearly holds, 0 otherwise.\n"
      "Rules:\n"
      "- Judge only what the image shows; do not infer from what usually happens.\n"
      "- When you are not sure, answer 0.\n"
      "- Judge every concept on its own, even when concepts seem related.\n"
      "- Answer with a JSON object only: no prose, no code fence.";
  std::string list;
  std::string example;
  for (size_t i = 0; i < concepts.size(); ++i) {
    const ConceptQuestion& c = concepts[i];
    absl::StrAppend(&list, "- \"", c.name, "\"", c.description.empty() ? "" : ": ", c.description, "\n");
    absl::StrAppend(&example, i == 0 ? "" : ", ", "\"", c.name, "\": 0 or 1");
  }
  p.user = absl::StrCat("Concepts (", concepts.size(), "):\n", list,
                        "\nReply with exactly these keys and nothing else, each an integer 0 or 1:\n{", example, "}");
  return p;
}

}  // namespace concepttree::vlm
