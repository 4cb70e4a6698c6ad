#include "common/vlm/skill_policy.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/status_macros.h"
#include "common/vlm/reply_json.h"

namespace concepttree::vlm {
namespace {

// A skill name without any whitespace: the form two spellings are compared in.
std::string Compact(const std::string& s) {
  std::string out;
  for (char c : s)
    if (!absl::ascii_isspace(static_cast<unsigned char>(c))) out.push_back(c);
  return out;
}

}  // namespace

absl::StatusOr<std::string> ParsePolicyReply(const std::string& content, const std::vector<std::string>& skills) {
  ASSIGN_OR_RETURN(const nlohmann::json j, ParseReplyObject(content));
  const auto it = j.find("skill");
  if (it == j.end()) return absl::InvalidArgumentError("the reply has no field 'skill'");
  if (!it->is_string())
    return absl::InvalidArgumentError(absl::StrCat("'skill' is a JSON ", it->type_name(), ", not a string"));
  if (j.size() != 1) return absl::InvalidArgumentError("the reply must hold only the field 'skill'");
  const std::string said = it->get<std::string>();
  for (const std::string& s : skills)
    if (Compact(s) == Compact(said)) return s;
  return absl::InvalidArgumentError(absl::StrCat("'", said.substr(0, 80), "' is not a skill of the library (",
                                                 absl::StrJoin(skills, "; "), ")"));
}

VlmSkillPolicy::VlmSkillPolicy(const ChatClient* client, std::string model, PolicyTask task, RetryPolicy policy,
                               AskHooks hooks)
    : client_(client), model_(std::move(model)), task_(std::move(task)), policy_(policy), hooks_(std::move(hooks)) {
  hooks_.json_mode = &json_mode_;
  system_ = absl::StrCat(
      "You are the high-level controller of a robot arm in a kitchen. You see the workspace through a fixed side "
      "camera. The robot's task: ", task_.task, task_.description.empty() ? "" : " - " + task_.description,
      ". It completes the task by running skills from this library, one at a time: ", absl::StrJoin(task_.skills, "; "),
      ". Look at the current image, work out which steps are already done, and choose the one skill to run next. "
      "Answer with one JSON object {\"skill\": \"<a skill exactly as written in the library>\"} and nothing else.");
}

SkillChoice VlmSkillPolicy::Choose(const std::string& png, const std::string& previous_png) {
  std::vector<ChatTurn> turns = {{"system", system_, ""}};
  if (!previous_png.empty())
    turns.push_back({"user", "The image at the previous step, before the last skill ran:", previous_png});
  turns.push_back({"user", "The current image. Which skill runs next?", png});
  SkillChoice c;
  c.asked = AskChecked(
      *client_, model_, turns, policy_,
      [&](const std::string& content) {
        absl::StatusOr<std::string> skill = ParsePolicyReply(content, task_.skills);
        if (skill.ok()) c.skill = *skill;
        return skill.status();
      },
      "Reply again with only {\"skill\": \"...\"}, the skill exactly as the library writes it.", hooks_);
  if (!c.asked.status.ok()) c.skill.clear();
  return c;
}

}  // namespace concepttree::vlm
