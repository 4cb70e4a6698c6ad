#include "services/sim_controller/sim_vlm_endpoint.h"

#include <chrono>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/util/sha256.h"
#include "httplib.h"
#include "nlohmann/json.hpp"

namespace concepttree::simctl {
namespace {

std::string Error(const std::string& message) { return nlohmann::json({{"error", {{"message", message}}}}).dump(); }

// The first image of the request, decoded from its data URL; "" when there is none.
std::string FirstImage(const nlohmann::json& request) {
  if (!request.contains("messages") || !request["messages"].is_array()) return "";
  for (const nlohmann::json& m : request["messages"]) {
    if (!m.is_object() || !m.contains("content") || !m["content"].is_array()) continue;
    for (const nlohmann::json& part : m["content"]) {
      if (!part.is_object() || part.value("type", "") != "image_url" || !part.contains("image_url")) continue;
      const nlohmann::json& u = part["image_url"];
      if (!u.is_object() || !u.contains("url") || !u["url"].is_string()) continue;
      const std::string url = u["url"].get<std::string>();
      const size_t comma = url.find(',');
      if (!absl::StartsWith(url, "data:") || comma == std::string::npos) continue;
      std::string bytes;
      if (absl::Base64Unescape(url.substr(comma + 1), &bytes)) return bytes;
    }
  }
  return "";
}

}  // namespace

absl::StatusOr<std::unique_ptr<SimVlmEndpoint>> SimVlmEndpoint::Start(const std::string& listen, std::string model,
                                                                      std::function<void(const std::string&)> log,
                                                                      std::function<int()> pending) {
  const size_t colon = listen.rfind(':');
  int port = -1;
  if (colon == std::string::npos || !absl::SimpleAtoi(listen.substr(colon + 1), &port) || port < 0 || port > 65535)
    return absl::InvalidArgumentError(absl::StrCat("--vlm_listen '", listen, "' is not HOST:PORT"));
  std::unique_ptr<SimVlmEndpoint> e(new SimVlmEndpoint());
  e->host_ = listen.substr(0, colon);
  e->model_ = std::move(model);
  e->log_ = std::move(log);
  e->pending_ = std::move(pending);
  e->server_ = std::make_unique<httplib::Server>();
  SimVlmEndpoint* self = e.get();
  e->server_->Post("/v1/chat/completions", [self](const httplib::Request& req, httplib::Response& res) {
    int status = 200;
    std::string reply, retry_after;
    self->Handle(req.body, &status, &reply, &retry_after);
    res.status = status;
    if (!retry_after.empty()) res.set_header("Retry-After", retry_after);
    res.set_content(reply, "application/json");
  });
  if (port == 0) {
    e->port_ = e->server_->bind_to_any_port(e->host_);
    if (e->port_ <= 0) return absl::UnavailableError(absl::StrCat("cannot listen on ", listen));
  } else {
    if (!e->server_->bind_to_port(e->host_, port)) return absl::UnavailableError(absl::StrCat("cannot listen on ", listen));
    e->port_ = port;
  }
  e->thread_ = std::thread([self] { self->server_->listen_after_bind(); });
  for (int i = 0; i < 500 && !e->server_->is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  return e;
}

SimVlmEndpoint::~SimVlmEndpoint() { Stop(); }

void SimVlmEndpoint::Stop() {
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

std::string SimVlmEndpoint::base_url() const { return absl::StrCat("http://", host_, ":", port_, "/v1"); }

void SimVlmEndpoint::Remember(const std::string& image_sha256, std::vector<std::pair<std::string, int>> values) {
  std::lock_guard<std::mutex> l(mu_);
  answers_[image_sha256] = std::move(values);
}

void SimVlmEndpoint::Handle(const std::string& body, int* status, std::string* reply, std::string* retry_after) {
  const nlohmann::json request = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (request.is_discarded() || !request.is_object()) {
    *status = 400;
    *reply = Error("the request body is not a JSON object");
    return;
  }
  const std::string image = FirstImage(request);
  if (image.empty()) {
    *status = 400;
    *reply = Error("the request holds no image (a data: URL in an image_url part)");
    return;
  }
  std::vector<std::pair<std::string, int>> values;
  {
    std::lock_guard<std::mutex> l(mu_);
    const auto it = answers_.find(util::Sha256Hex(image));
    if (it != answers_.end()) values = it->second;
  }
  if (values.empty()) {
    const int waiting = pending_ ? pending_() : 0;
    *status = waiting > 0 ? 503 : 422;
    if (waiting > 0) *retry_after = "1";
    *reply = Error(waiting > 0 ? absl::StrCat(waiting, " windows are still on their way to the store; retry")
                               : "the simulated VLM answers only about frames its cell rendered and stored");
    return;
  }
  nlohmann::json answer = nlohmann::json::object();
  for (const auto& [name, v] : values) answer[name] = v;
  const std::string content = answer.dump();
  ++answered_;
  *reply = nlohmann::json({{"id", absl::StrCat("sim-", answered_.load())},
                           {"object", "chat.completion"},
                           {"model", model_},
                           {"choices", {{{"index", 0},
                                         {"message", {{"role", "assistant"}, {"content", content}}},
                                         {"finish_reason", "stop"}}}},
                           // Token counts as a hosted VLM would report them, roughly: 4 bytes each.
                           {"usage",
                            {{"prompt_tokens", static_cast<int64_t>(body.size() / 4)},
                             {"completion_tokens", static_cast<int64_t>(content.size() / 4 + 1)}}}})
               .dump();
}

}  // namespace concepttree::simctl
