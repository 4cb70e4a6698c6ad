#include "common/vlm/label_reply.h"

#include <map>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "common/vlm/reply_json.h"

namespace concepttree::vlm {
namespace {

std::string Shown(const std::string& key) {
  return key.size() <= 60 ? key : absl::StrCat(key.substr(0, 57), "...");
}

}  // namespace

absl::StatusOr<std::vector<uint8_t>> ParseLabelReply(absl::string_view content,
                                                     const std::vector<std::string>& concept_names) {
  ASSIGN_OR_RETURN(const nlohmann::json j, ParseReplyObject(content));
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
