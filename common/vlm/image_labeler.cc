#include "common/vlm/image_labeler.h"

#include "common/vlm/label_reply.h"

namespace concepttree::vlm {

ImageLabeler::ImageLabeler(const ChatClient* client, std::string model, const std::vector<ConceptQuestion>& concepts,
                           RetryPolicy policy, std::function<absl::Status()> admit,
                           std::function<void(double)> sleep)
    : client_(client),
      model_(std::move(model)),
      prompt_(BuildLabelPrompt(concepts)),
      policy_(policy),
      admit_(std::move(admit)),
      sleep_(std::move(sleep)) {
  for (const ConceptQuestion& c : concepts) names_.push_back(c.name);
}

LabelAnswer ImageLabeler::Label(const std::string& png) {
  LabelAnswer a;
  const std::vector<ChatTurn> turns = {{"system", prompt_.system, ""}, {"user", prompt_.user, png}};
  AskHooks hooks;
  hooks.admit = admit_;
  hooks.sleep = sleep_;
  hooks.json_mode = &json_mode_;
  hooks.max_raw_reply_bytes = kMaxLabelReplyBytes;
  const Asked asked = AskChecked(
      *client_, model_, turns, policy_,
      [&](const std::string& content) {
        absl::StatusOr<std::vector<uint8_t>> labels = ParseLabelReply(content, names_);
        if (labels.ok()) a.labels = *std::move(labels);
        return labels.status();
      },
      "Reply again with only the JSON object: every listed concept once, each 0 or 1.", hooks);
  a.status = asked.status;
  if (!a.status.ok()) a.labels.clear();
  a.raw_reply = asked.raw_reply;
  a.model = asked.model;
  a.prompt_tokens = asked.prompt_tokens;
  a.completion_tokens = asked.completion_tokens;
  a.latency_ms = asked.latency_ms;
  a.requests = asked.requests;
  return a;
}

}  // namespace concepttree::vlm
