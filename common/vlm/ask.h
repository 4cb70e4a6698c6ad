// One question to a chat model whose answer must pass a check: the retry loop every asker
// shares (the concept labeller, the concept-set proposer, the VLM policy). Transient failures
// (connection, timeout, 429, 5xx, a reply that is not the API's JSON) are retried with
// exponential backoff, honouring Retry-After; a server that refuses `response_format` is
// asked again without it (and told so through `json_mode`); an answer the check rejects is
// asked again with the reason, up to `answer_retries` times; after that the question fails
// with the last reason — the caller never gets an unchecked answer.
//
//   Asked a = AskChecked(client, "gpt-4o", turns, policy,
//                        [&](const std::string& content) { return Parse(content, &out); },
//                        "Reply again with only the JSON object.", hooks);
//   if (a.status.ok()) use(out);
//
// Thread-safety: reentrant; `json_mode` may be shared between threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/vlm/chat_client.h"

namespace concepttree::vlm {

struct RetryPolicy {
  int max_requests = 6;        // HTTP requests per question, retries included
  int answer_retries = 1;      // re-asks after an answer the check rejects
  double backoff_initial_s = 0.5;
  double backoff_max_s = 8;
  double retry_after_max_s = 60;  // a longer Retry-After is cut to this
};

struct Asked {
  absl::Status status;        // OK: the check accepted raw_reply
  std::string raw_reply;      // the last answer's content (or the last HTTP body), capped
  std::string model;          // as the server named it (the requested one if it did not)
  int64_t prompt_tokens = 0;  // summed over the requests
  int64_t completion_tokens = 0;
  double latency_ms = 0;      // summed over the requests
  int requests = 0;
};

struct AskHooks {
  // Asked before every HTTP request (a job's rate limit and request budget): it may block, and
  // a non-OK status ends the question with that status.
  std::function<absl::Status()> admit;
  // The backoff's clock (tests pass a recorder); default: sleep.
  std::function<void(double seconds)> sleep;
  // Whether to send response_format {"type": "json_object"}; cleared when the server refuses
  // it. nullptr: never send it.
  std::atomic<bool>* json_mode = nullptr;
  int max_tokens = 1024;
  size_t max_raw_reply_bytes = 64 * 1024;
};

// `check` returns OK to accept an answer's content, else the reason (sent back to the model,
// followed by `reask`).
Asked AskChecked(const ChatClient& client, const std::string& model, std::vector<ChatTurn> turns,
                 const RetryPolicy& policy, const std::function<absl::Status(const std::string& content)>& check,
                 const std::string& reask, const AskHooks& hooks);

}  // namespace concepttree::vlm
