#include "common/vlm/image_labeler.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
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
  if (!sleep_)
    sleep_ = [](double s) { std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, s))); };
}

LabelAnswer ImageLabeler::Label(const std::string& png) {
  LabelAnswer a;
  a.model = model_;
  std::vector<ChatTurn> turns = {{"system", prompt_.system, ""}, {"user", prompt_.user, png}};
  int answer_retries_left = policy_.answer_retries;
  double backoff = policy_.backoff_initial_s;
  absl::Status last = absl::UnavailableError("no request was sent");
  while (a.requests < policy_.max_requests) {
    if (admit_) {
      if (absl::Status s = admit_(); !s.ok()) {
        a.status = s;
        return a;
      }
    }
    const bool json_mode = json_mode_.load();
    ChatOutcome o = client_->Complete(ChatRequestJson(model_, turns, json_mode));
    ++a.requests;
    a.latency_ms += o.latency_ms;
    if (!o.status.ok()) {
      a.raw_reply = o.body.substr(0, 4096);
      last = o.status;
      if (o.http_status == 400 && json_mode && absl::StrContains(o.body, "response_format")) {
        json_mode_ = false;  // the server has no JSON mode: the prompt alone asks for JSON
        continue;
      }
      if (!o.retryable) break;
      double wait = backoff;  // the server's Retry-After, else the doubling backoff
      if (o.retry_after_s >= 0) wait = std::min(o.retry_after_s, policy_.retry_after_max_s);
      else backoff = std::min(backoff * 2, policy_.backoff_max_s);
      if (a.requests < policy_.max_requests) sleep_(wait);
      continue;
    }
    a.prompt_tokens += o.reply.prompt_tokens;
    a.completion_tokens += o.reply.completion_tokens;
    if (!o.reply.model.empty()) a.model = o.reply.model;
    a.raw_reply = o.reply.content.substr(0, kMaxLabelReplyBytes);
    absl::StatusOr<std::vector<uint8_t>> labels = ParseLabelReply(o.reply.content, names_);
    if (labels.ok() && o.reply.finish_reason == "length")
      labels = absl::InvalidArgumentError("the reply was cut off (finish_reason 'length')");
    if (labels.ok()) {
      a.labels = *std::move(labels);
      a.status = absl::OkStatus();
      return a;
    }
    last = absl::InvalidArgumentError(absl::StrCat("invalid answer: ", labels.status().message()));
    if (answer_retries_left-- <= 0) break;
    // Ask again with the reason, the rejected answer in the conversation.
    turns.push_back({"assistant", o.reply.content.substr(0, 4096), ""});
    turns.push_back({"user",
                     absl::StrCat("That answer was rejected: ", labels.status().message(),
                                  ". Reply again with only the JSON object: every listed concept once, each 0 or 1."),
                     ""});
  }
  a.status = last;
  if (a.requests >= policy_.max_requests && absl::IsUnavailable(last))
    a.status = absl::UnavailableError(absl::StrCat(last.message(), " (after ", a.requests, " requests)"));
  return a;
}

}  // namespace concepttree::vlm
