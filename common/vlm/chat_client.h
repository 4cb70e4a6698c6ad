// An OpenAI-compatible chat-completions client (POST {base_url}/chat/completions), the one
// transport to hosted VLMs and to local vLLM / Ollama servers. One call is one HTTP request:
// the outcome says whether it may be retried (connection failures, timeouts, 429, 5xx, a
// reply that is not the API's JSON) and how long the server asked to wait (Retry-After);
// the caller owns the retry loop (image_labeler.h). HTTP and TLS through cpp-httplib (with
// OpenSSL: https:// base URLs work). The API key goes in the Authorization header only: it
// is never logged and never part of an error message.
//
//   ChatClient client({.base_url = "http://127.0.0.1:8089/v1", .api_key = key});
//   ChatOutcome o = client.Complete(ChatRequestJson("gpt-4o", prompt, png, /*json_mode=*/true));
//   if (o.status.ok()) use(o.reply.content);
//
// Thread-safety: Complete may be called from several threads (one connection per call).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace concepttree::vlm {

struct ChatEndpoint {
  std::string base_url{};  // e.g. "https://api.openai.com/v1" or "http://127.0.0.1:11434/v1"
  std::string api_key{};   // may be empty (local servers)
  int connect_timeout_ms = 10000;
  int timeout_ms = 60000;             // reading the reply
  size_t max_reply_bytes = 1 << 20;   // a longer HTTP body is refused
};

// base_url checked: http:// or https://, a host, an optional port and path. InvalidArgument
// names what is wrong.
absl::Status ValidateBaseUrl(const std::string& base_url);

// One message turn of a conversation (the retry appends the rejected answer and the reason).
struct ChatTurn {
  std::string role;  // "system", "user", "assistant"
  std::string text;
  std::string image_png;  // optional: sent as a data:image/png;base64 URL after the text
};

// The request body. json_mode adds response_format {"type": "json_object"}.
nlohmann::json ChatRequestJson(const std::string& model, const std::vector<ChatTurn>& turns, bool json_mode,
                               int max_tokens = 1024);

struct ChatReply {
  std::string content;        // choices[0].message.content
  std::string finish_reason;  // "stop", "length", ...
  int64_t prompt_tokens = 0;
  int64_t completion_tokens = 0;
  std::string model;          // as the server names it
};

// Parses a 200 reply body. InvalidArgument names the missing or malformed field.
absl::StatusOr<ChatReply> ParseChatReply(const std::string& body);

struct ChatOutcome {
  absl::Status status;       // OK: reply holds the answer
  bool retryable = false;    // transient: the same request may be sent again
  double retry_after_s = -1; // the server's Retry-After, when it gave one
  int http_status = 0;       // 0: no HTTP reply (connection failure, timeout)
  std::string body;          // the raw HTTP body (capped at max_reply_bytes)
  ChatReply reply;
  double latency_ms = 0;
};

class ChatClient {
 public:
  explicit ChatClient(ChatEndpoint endpoint);
  ChatOutcome Complete(const nlohmann::json& request) const;
  const ChatEndpoint& endpoint() const { return endpoint_; }

 private:
  ChatEndpoint endpoint_;
  std::string origin_;  // scheme://host[:port]
  std::string path_;    // base path + "/chat/completions"
};

}  // namespace concepttree::vlm
