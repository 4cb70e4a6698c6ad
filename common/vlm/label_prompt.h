// The concept-labelling prompt (paper App. A.2, in our own words): the instructions a VLM gets
// with one image and a task's frozen concept set, asking for a strict JSON object with one 0/1
// value per concept. Versioned: a changed wording is a new kLabelPromptVersion, so cached and
// stored answers stay tied to the prompt that produced them.
//
//   LabelPrompt p = BuildLabelPrompt({{"door_open", "the fridge door is open"}, ...});
//   // p.system: the rules; p.user: the concepts to judge and the output format
//
// Thread-safety: pure functions.
#pragma once

#include <string>
#include <vector>

namespace concepttree::vlm {

inline constexpr char kLabelPromptVersion[] = "ct-label-v1";

struct ConceptQuestion {
  std::string name;         // e.g. "bread_inside_microwave"
  std::string description;  // optional; what the concept means for an annotator
};

struct LabelPrompt {
  std::string version = kLabelPromptVersion;
  std::string system;  // the rules
  std::string user;    // the concept list and the output format (sent with the image)
};

LabelPrompt BuildLabelPrompt(const std::vector<ConceptQuestion>& concepts);

}  // namespace concepttree::vlm
