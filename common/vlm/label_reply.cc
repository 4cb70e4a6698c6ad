#include "common/vlm/label_reply.h"

#include <map>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "nlohmann/json.hpp"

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

std::string Shown(const std::string& key) {
  return key.size() <= 60 ? key : absl::StrCat(key.substr(0, 57), "...");
}

}  // namespace

absl::StatusOr<std::vector<uint8_t>> ParseLabelReply(absl::string_view content,
                                                     const std::vector<std::string>& concept_names) {
  if (content.size() > kMaxLabelReplyBytes)
    return absl::InvalidArgumentError(
        absl::StrCat("the reply is ", content.size(), " bytes; at most ", kMaxLabelReplyBytes, " are read"));
  const absl::string_view body = StripFence(content);
  if (body.empty()) return absl::InvalidArgumentError("the reply is empty (or an unclosed code fence)");
  nlohmann::json j = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("the reply is not valid JSON");
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat("the reply is a JSON ", j.type_name(), ", not an object"));
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < concept_names.size(); ++i) index.emplace(concept_names[i], i);
  std::vector<uint8_t> values(concept_names.size(), 0);
  std::vector<bool> seen(concept_names.size(), false);
  for (const auto& [key, v] : j.items()) {
    const auto it = index.find(key);
    if (it == index.end()) return absl::InvalidArgumentError(absl::StrCat("unknown concept '", Shown(key), "'"));
    // Integers 0 and 1 only: not true/false, "1", 1.0 or 2.
    if (!v.is_number_integer() || (v.get<int64_t>() != 0 && v.get<int64_t>() != 1))
      return absl::InvalidArgumentError(
          absl::StrCat("concept '", key, "' is ", Shown(v.dump()), "; the value must be the integer 0 or 1"));
    values[it->second] = static_cast<uint8_t>(v.get<int64_t>());
    seen[it->second] = true;
  }
  for (size_t i = 0; i < concept_names.size(); ++i)
    if (!seen[i]) return absl::InvalidArgumentError(absl::StrCat("missing concept '", concept_names[i], "'"));
  return values;
}

}  // namespace concepttree::vlm
