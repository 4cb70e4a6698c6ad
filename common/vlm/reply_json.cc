#include "common/vlm/reply_json.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"

namespace concepttree::vlm {
namespace {

// The text inside one ```json ... ``` (or ``` ... ```) fence; the text itself otherwise.
absl::string_view StripFence(absl::string_view s) {
  s = absl::StripAsciiWhitespace(s);
  if (!absl::ConsumePrefix(&s, "```")) return s;
  if (!absl::ConsumeSuffix(&s, "```")) return absl::string_view();  // an open fence: not JSON
  const size_t eol = s.find('\n');
  if (eol != absl::string_view::npos && absl::StripAsciiWhitespace(s.substr(0, eol)).find_first_of("{[") ==
                                           absl::string_view::npos)
    s.remove_prefix(eol + 1);  // the fence's language tag
  return absl::StripAsciiWhitespace(s);
}

}  // namespace

absl::StatusOr<nlohmann::json> ParseReplyObject(absl::string_view content) {
  if (content.size() > kMaxReplyBytes)
    return absl::InvalidArgumentError(
        absl::StrCat("the reply is ", content.size(), " bytes; at most ", kMaxReplyBytes, " are read"));
  const absl::string_view body = StripFence(content);
  if (body.empty()) return absl::InvalidArgumentError("the reply is empty (or an unclosed code fence)");
  nlohmann::json j = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("the reply is not valid JSON");
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat("the reply is a JSON ", j.type_name(), ", not an object"));
  return j;
}

}  // namespace concepttree::vlm
