// The JSON object inside a chat model's answer, shared by every parser of answers (labels,
// concept proposals, the VLM policy's skill). The answer must be one JSON object; the one
// leniency is a single Markdown code fence around it (```json ... ```), which local servers
// often add. InvalidArgument names the problem: too long, empty, an unclosed fence, not JSON,
// not an object.
//
// Thread-safety: pure function.
#pragma once

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "nlohmann/json.hpp"

namespace concepttree::vlm {

// Answers longer than this are refused before parsing.
inline constexpr size_t kMaxReplyBytes = 64 * 1024;

absl::StatusOr<nlohmann::json> ParseReplyObject(absl::string_view content);

}  // namespace concepttree::vlm
