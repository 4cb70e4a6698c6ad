// Asks a VLM for the concept labels of one image (paper App. A.2): the versioned prompt
// (label_prompt.h) with the image, the answer validated (label_reply.h) through the shared
// retry loop (ask.h): transient failures retried with backoff, an invalid answer asked again
// once with the reason; after that the image is a failure with the last reason — never
// filled in.
//
//   ImageLabeler labeler(&client, "gpt-4o", questions, {});
//   LabelAnswer a = labeler.Label(png);
//   if (a.status.ok()) store(a.labels, a.raw_reply, a.prompt_tokens, ...);
//
// `admit` is asked before every HTTP request (the job's rate limit and request budget: it may
// block, and a non-OK status ends the image with that status). `sleep` is the backoff's clock
// (tests pass a recorder).
//
// Thread-safety: Label may run on several threads at once.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/vlm/ask.h"
#include "common/vlm/chat_client.h"
#include "common/vlm/label_prompt.h"

namespace concepttree::vlm {

struct LabelAnswer {
  absl::Status status;          // OK: labels holds the answer; else why the image failed
  std::vector<uint8_t> labels;  // concept order
  std::string raw_reply;        // the last answer's content (or the last HTTP body)
  std::string model;            // as the server named it (the requested one if it did not)
  int64_t prompt_tokens = 0;    // summed over the requests
  int64_t completion_tokens = 0;
  double latency_ms = 0;        // summed over the requests
  int requests = 0;
};

class ImageLabeler {
 public:
  ImageLabeler(const ChatClient* client, std::string model, const std::vector<ConceptQuestion>& concepts,
               RetryPolicy policy, std::function<absl::Status()> admit = nullptr,
               std::function<void(double seconds)> sleep = nullptr);

  LabelAnswer Label(const std::string& png);
  const LabelPrompt& prompt() const { return prompt_; }

 private:
  const ChatClient* client_;
  std::string model_;
  std::vector<std::string> names_;
  LabelPrompt prompt_;
  RetryPolicy policy_;
  std::function<absl::Status()> admit_;
  std::function<void(double)> sleep_;
  std::atomic<bool> json_mode_{true};  // off once the server refuses response_format
};

}  // namespace concepttree::vlm
