// The VLM-policy baseline (the paper's first compared method): a VLM is shown the side-camera
// frame (and, with history, the previous step's frame first), told the task and its skill
// library, and asked for the one skill to run next as {"skill": "..."}. The answer must name a
// skill of the library (spaces inside the parentheses are not significant: "move(bread,plate)"
// is "move(bread, plate)"); anything else is asked again once with the reason (ask.h), then the
// step has no skill — counted wrong by the caller, never guessed.
//
//   VlmSkillPolicy policy(&client, "gpt-4o", {.task = "heat-bread", .skills = ...}, {}, hooks);
//   SkillChoice c = policy.Choose(png, previous_png_or_empty);
//   if (c.asked.status.ok()) use(c.skill);
//
// Thread-safety: Choose may run on several threads at once.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/vlm/ask.h"
#include "common/vlm/chat_client.h"

namespace concepttree::vlm {

inline constexpr char kPolicyPromptVersion[] = "ct-policy-v1";

struct PolicyTask {
  std::string task;
  std::string description{};                   // optional: what the task is, in a sentence
  std::vector<std::string> skills{};           // the skill library
};

// The library skill an answer names; InvalidArgument says why there is none.
absl::StatusOr<std::string> ParsePolicyReply(const std::string& content, const std::vector<std::string>& skills);

struct SkillChoice {
  std::string skill;  // empty unless asked.status is OK
  Asked asked;
};

class VlmSkillPolicy {
 public:
  VlmSkillPolicy(const ChatClient* client, std::string model, PolicyTask task, RetryPolicy policy, AskHooks hooks);

  // `previous_png` empty: no history (or the first step).
  SkillChoice Choose(const std::string& png, const std::string& previous_png);

  const std::string& system_prompt() const { return system_; }

 private:
  const ChatClient* client_;
  std::string model_;
  PolicyTask task_;
  RetryPolicy policy_;
  AskHooks hooks_;
  std::atomic<bool> json_mode_{true};
  std::string system_;
};

}  // namespace concepttree::vlm
