// Validation of a VLM's concept-label answer: a JSON object with exactly the concept set's
// names as keys, each the integer 0 or 1. Anything else is rejected with a reason that names
// the problem (sent back to the VLM on a retry, stored with the window when it fails); an
// answer is never completed or repaired. The one leniency: a single Markdown code fence
// around the object (reply_json.h).
//
//   absl::StatusOr<std::vector<uint8_t>> v = ParseLabelReply(content, {"door_open", "cup_visible"});
//   // v: {1, 0} in the order of the names; InvalidArgument("missing concept 'cup_visible'") ...
//
// Thread-safety: pure function.
#pragma once

#include <cstdint>
#include <string>
#include "absl/strings/string_view.h"
#include <vector>

#include "absl/status/statusor.h"
#include "common/vlm/reply_json.h"

namespace concepttree::vlm {

// Replies longer than this are refused before parsing (reply_json.h).
inline constexpr size_t kMaxLabelReplyBytes = kMaxReplyBytes;

absl::StatusOr<std::vector<uint8_t>> ParseLabelReply(absl::string_view content,
                                                     const std::vector<std::string>& concept_names);

}  // namespace concepttree::vlm
