// The concept-set review file: what `ctree concepts propose` writes for a person to review and
// edit, and what `ctree concepts validate` / `freeze` read (paper App. A.1: candidates from an
// LLM, then a manual review against fixed criteria, then a frozen set). JSON, format
// "ct-concept-set-v1":
//
//   {
//     "format": "ct-concept-set-v1",
//     "task": "heat-bread",
//     "objects": ["bread", "microwave", "plate", "switch"],     // the names' vocabulary
//     "concepts": [
//       {"name": "microwave_door_open", "type": "appliance_state", "description": "..."},
//       {"name": "plate_contains_object", "exception": "kept: the plate's load is the cue"}
//     ],
//     "dropped": [{"name": "bread_warm", "reason": "'bread_warm' fits none of ..."}],
//     "proposal": {"model": "...", "prompt_version": "ct-concepts-v1", ...}
//   }
//
// `objects` starts as the skill library's objects; a reviewer may add objects the library does
// not name (a cup that only appears, never moves). A name outside the grammar stays only with an
// `exception` saying why the reviewer kept it. `type` is written for the reviewer and recomputed
// on reading; `dropped` and `proposal` are kept for the record and never stored as concepts.
//
// Thread-safety: pure functions.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace concepttree::concept_set {

inline constexpr char kReviewFileFormat[] = "ct-concept-set-v1";
inline constexpr int kMaxConcepts = 128;
inline constexpr size_t kMaxDescriptionBytes = 500;

struct ReviewedConcept {
  std::string name;
  std::string description;
  std::string exception;  // why a name outside the grammar is kept (empty: it must fit)
  std::string type;       // ConceptTypeName, or "exception"; filled by ValidateReviewFile
};

struct DroppedConcept {
  std::string name;
  std::string reason;
};

struct ReviewFile {
  std::string task;
  std::vector<std::string> objects;
  std::vector<ReviewedConcept> concepts;
  std::vector<DroppedConcept> dropped;
  nlohmann::json proposal = nlohmann::json::object();
};

// Parses the JSON; InvalidArgument names `source`, the field and the problem (an unknown field
// too: a typo must not silently drop a reviewer's edit).
absl::StatusOr<ReviewFile> ParseReviewFile(const std::string& text, const std::string& source);
std::string FormatReviewFile(const ReviewFile& file);

// The review's checks: at least one and at most kMaxConcepts concepts, no name twice, each
// name in the grammar over `objects` or carrying an exception, descriptions of at most
// kMaxDescriptionBytes. Fills each concept's type. InvalidArgument lists every problem, one
// per line.
absl::Status ValidateReviewFile(ReviewFile& file);

}  // namespace concepttree::concept_set
