#include "common/vlm/chat_client.h"

#include <chrono>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "common/util/elapsed.h"
#include "httplib.h"

namespace concepttree::vlm {
namespace {

struct ParsedUrl {
  std::string origin;  // scheme://host[:port]
  std::string path;    // "" or "/v1"
};

absl::StatusOr<ParsedUrl> ParseUrl(const std::string& url) {
  absl::string_view rest = url;
  std::string scheme;
  if (absl::ConsumePrefix(&rest, "http://")) scheme = "http";
  else if (absl::ConsumePrefix(&rest, "https://")) scheme = "https";
  else return absl::InvalidArgumentError(absl::StrCat("endpoint '", url, "' must start with http:// or https://"));
  const size_t slash = rest.find('/');
  const absl::string_view host_port = rest.substr(0, slash);
  absl::string_view path = slash == absl::string_view::npos ? absl::string_view() : rest.substr(slash);
  if (host_port.empty()) return absl::InvalidArgumentError(absl::StrCat("endpoint '", url, "' names no host"));
  for (char c : host_port)
    if (!(absl::ascii_isalnum(c) || c == '.' || c == '-' || c == ':' || c == '[' || c == ']'))
      return absl::InvalidArgumentError(absl::StrCat("endpoint '", url, "': the host holds '", std::string(1, c), "'"));
  if (path.find_first_of("?#") != absl::string_view::npos)
    return absl::InvalidArgumentError(absl::StrCat("endpoint '", url, "' must not carry a query or fragment"));
  while (absl::ConsumeSuffix(&path, "/")) {
  }
  return ParsedUrl{absl::StrCat(scheme, "://", host_port), std::string(path)};
}

double RetryAfterSeconds(const httplib::Headers& headers) {
  const auto it = headers.find("Retry-After");
  if (it == headers.end()) return -1;
  double s = 0;
  if (!absl::SimpleAtod(absl::StripAsciiWhitespace(it->second), &s) || !(s >= 0)) return -1;  // HTTP dates ignored
  return s;
}

}  // namespace

absl::Status ValidateBaseUrl(const std::string& base_url) { return ParseUrl(base_url).status(); }

nlohmann::json ChatRequestJson(const std::string& model, const std::vector<ChatTurn>& turns, bool json_mode,
                               int max_tokens) {
  nlohmann::json messages = nlohmann::json::array();
  for (const ChatTurn& t : turns) {
    if (t.image_png.empty()) {
      messages.push_back({{"role", t.role}, {"content", t.text}});
      continue;
    }
    nlohmann::json parts = nlohmann::json::array();
    parts.push_back({{"type", "text"}, {"text", t.text}});
    parts.push_back({{"type", "image_url"},
                     {"image_url", {{"url", absl::StrCat("data:image/png;base64,", absl::Base64Escape(t.image_png))}}}});
    messages.push_back({{"role", t.role}, {"content", parts}});
  }
  nlohmann::json j = {{"model", model}, {"messages", messages}, {"temperature", 0}, {"max_tokens", max_tokens}};
  if (json_mode) j["response_format"] = {{"type", "json_object"}};
  return j;
}

absl::StatusOr<ChatReply> ParseChatReply(const std::string& body) {
  const nlohmann::json j = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError("the server's reply is not a JSON object");
  const auto choices = j.find("choices");
  if (choices == j.end() || !choices->is_array()) return absl::InvalidArgumentError("the reply has no 'choices' list");
  if (choices->empty()) return absl::InvalidArgumentError("the reply's 'choices' list is empty");
  const nlohmann::json& c = (*choices)[0];
  if (!c.is_object() || !c.contains("message") || !c["message"].is_object())
    return absl::InvalidArgumentError("choices[0] has no 'message' object");
  const nlohmann::json& m = c["message"];
  ChatReply r;
  if (!m.contains("content") || !m["content"].is_string())
    return absl::InvalidArgumentError("choices[0].message.content is not a string");
  r.content = m["content"].get<std::string>();
  if (c.contains("finish_reason") && c["finish_reason"].is_string()) r.finish_reason = c["finish_reason"].get<std::string>();
  if (j.contains("model") && j["model"].is_string()) r.model = j["model"].get<std::string>();
  if (j.contains("usage") && j["usage"].is_object()) {
    const nlohmann::json& u = j["usage"];
    if (u.contains("prompt_tokens") && u["prompt_tokens"].is_number_integer()) r.prompt_tokens = u["prompt_tokens"].get<int64_t>();
    if (u.contains("completion_tokens") && u["completion_tokens"].is_number_integer())
      r.completion_tokens = u["completion_tokens"].get<int64_t>();
  }
  return r;
}

ChatClient::ChatClient(ChatEndpoint endpoint) : endpoint_(std::move(endpoint)) {
  absl::StatusOr<ParsedUrl> u = ParseUrl(endpoint_.base_url);
  if (u.ok()) {
    origin_ = u->origin;
    path_ = u->path + "/chat/completions";
  }
}

ChatOutcome ChatClient::Complete(const nlohmann::json& request) const {
  ChatOutcome out;
  if (origin_.empty()) {
    out.status = ValidateBaseUrl(endpoint_.base_url);
    return out;
  }
  httplib::Client cli(origin_);
  cli.set_connection_timeout(std::chrono::milliseconds(endpoint_.connect_timeout_ms));
  cli.set_read_timeout(std::chrono::milliseconds(endpoint_.timeout_ms));
  cli.set_write_timeout(std::chrono::milliseconds(endpoint_.timeout_ms));
  httplib::Request req;
  req.method = "POST";
  req.path = path_;
  req.body = request.dump();
  req.set_header("Content-Type", "application/json");
  req.set_header("Accept", "application/json");
  if (!endpoint_.api_key.empty()) req.set_header("Authorization", absl::StrCat("Bearer ", endpoint_.api_key));
  bool too_long = false;
  req.content_receiver = [&](const char* data, size_t n, uint64_t, uint64_t) {
    if (out.body.size() + n > endpoint_.max_reply_bytes) {
      too_long = true;
      return false;
    }
    out.body.append(data, n);
    return true;
  };
  httplib::Response res;
  httplib::Error err = httplib::Error::Success;
  const auto t0 = std::chrono::steady_clock::now();
  const bool sent = cli.send(req, res, err);
  out.latency_ms = util::MillisecondsSince(t0);
  if (too_long) {
    out.status = absl::ResourceExhaustedError(
        absl::StrCat("the server's reply is longer than ", endpoint_.max_reply_bytes, " bytes"));
    out.http_status = res.status;
    return out;
  }
  if (!sent) {
    out.retryable = true;
    out.status = err == httplib::Error::Read || err == httplib::Error::Connection || err == httplib::Error::ConnectionTimeout
                     ? absl::UnavailableError(absl::StrCat("no reply from ", origin_, ": ", httplib::to_string(err)))
                     : absl::UnavailableError(absl::StrCat("request to ", origin_, " failed: ", httplib::to_string(err)));
    if (err == httplib::Error::Read && out.latency_ms >= endpoint_.timeout_ms * 0.9)
      out.status = absl::DeadlineExceededError(absl::StrCat("no reply from ", origin_, " within ", endpoint_.timeout_ms, " ms"));
    return out;
  }
  out.http_status = res.status;
  const std::string what = absl::StrCat("the server answered HTTP ", res.status);
  if (res.status == 429) {
    out.retryable = true;
    out.retry_after_s = RetryAfterSeconds(res.headers);
    out.status = absl::ResourceExhaustedError(absl::StrCat(what, " (rate limited)"));
    return out;
  }
  if (res.status >= 500) {
    out.retryable = true;
    out.status = absl::UnavailableError(what);
    return out;
  }
  if (res.status == 401) {
    out.status = absl::UnauthenticatedError(absl::StrCat(what, ": the API key was refused"));
    return out;
  }
  if (res.status == 403) {
    out.status = absl::PermissionDeniedError(absl::StrCat(what, ": the API key may not use this model"));
    return out;
  }
  if (res.status != 200) {
    out.status = absl::InvalidArgumentError(absl::StrCat(what, ": ", out.body.substr(0, 300)));
    return out;
  }
  const std::string type = res.get_header_value("Content-Type");
  if (!absl::StrContains(absl::AsciiStrToLower(type), "application/json")) {
    out.retryable = true;  // a proxy's page, not the API: worth another try
    out.status = absl::UnavailableError(absl::StrCat("the reply's content type is '", type, "', not application/json"));
    return out;
  }
  absl::StatusOr<ChatReply> reply = ParseChatReply(out.body);
  if (!reply.ok()) {
    out.retryable = true;
    out.status = reply.status();
    return out;
  }
  out.reply = *std::move(reply);
  return out;
}

}  // namespace concepttree::vlm
