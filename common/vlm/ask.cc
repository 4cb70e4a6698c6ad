#include "common/vlm/ask.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace concepttree::vlm {

Asked AskChecked(const ChatClient& client, const std::string& model, std::vector<ChatTurn> turns,
                 const RetryPolicy& policy, const std::function<absl::Status(const std::string& content)>& check,
                 const std::string& reask, const AskHooks& hooks) {
  const auto sleep = hooks.sleep ? hooks.sleep : [](double s) {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, s)));
  };
  Asked a;
  a.model = model;
  int answer_retries_left = policy.answer_retries;
  double backoff = policy.backoff_initial_s;
  absl::Status last = absl::UnavailableError("no request was sent");
  while (a.requests < policy.max_requests) {
    if (hooks.admit) {
      if (absl::Status s = hooks.admit(); !s.ok()) {
        a.status = s;
        return a;
      }
    }
    const bool json_mode = hooks.json_mode != nullptr && hooks.json_mode->load();
    ChatOutcome o = client.Complete(ChatRequestJson(model, turns, json_mode, hooks.max_tokens));
    ++a.requests;
    a.latency_ms += o.latency_ms;
    if (!o.status.ok()) {
      a.raw_reply = o.body.substr(0, std::min<size_t>(4096, hooks.max_raw_reply_bytes));
      last = o.status;
      if (o.http_status == 400 && json_mode && absl::StrContains(o.body, "response_format")) {
        *hooks.json_mode = false;  // the server has no JSON mode: the prompt alone asks for JSON
        continue;
      }
      if (!o.retryable) break;
      double wait = backoff;  // the server's Retry-After, else the doubling backoff
      if (o.retry_after_s >= 0) wait = std::min(o.retry_after_s, policy.retry_after_max_s);
      else backoff = std::min(backoff * 2, policy.backoff_max_s);
      if (a.requests < policy.max_requests) sleep(wait);
      continue;
    }
    a.prompt_tokens += o.reply.prompt_tokens;
    a.completion_tokens += o.reply.completion_tokens;
    if (!o.reply.model.empty()) a.model = o.reply.model;
    a.raw_reply = o.reply.content.substr(0, hooks.max_raw_reply_bytes);
    absl::Status verdict = check(o.reply.content);
    if (verdict.ok() && o.reply.finish_reason == "length")
      verdict = absl::InvalidArgumentError("the reply was cut off (finish_reason 'length')");
    if (verdict.ok()) {
      a.status = absl::OkStatus();
      return a;
    }
    last = absl::InvalidArgumentError(absl::StrCat("invalid answer: ", verdict.message()));
    if (answer_retries_left-- <= 0) break;
    // Ask again with the reason, the rejected answer in the conversation.
    turns.push_back({"assistant", o.reply.content.substr(0, 4096), ""});
    turns.push_back({"user", absl::StrCat("That answer was rejected: ", verdict.message(), ". ", reask), ""});
  }
  a.status = last;
  if (a.requests >= policy.max_requests && absl::IsUnavailable(last))
    a.status = absl::UnavailableError(absl::StrCat(last.message(), " (after ", a.requests, " requests)"));
  return a;
}

}  // namespace concepttree::vlm
