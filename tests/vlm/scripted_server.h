// Test helper: an OpenAI-compatible chat-completions server on loopback that answers each POST
// with the next scripted reply (status, body, content type, Retry-After, delay) and keeps the
// requests; once the script is used up it answers a completion with a fixed content.
//
//   ScriptedServer server(R"({"door_open": 1})");
//   server.Then({429, "slow down", "text/plain", "0"});
//   ChatClient client({.base_url = server.base_url()});
//
// Thread-safety: the handlers run on the server's threads; Then / requests lock.
#pragma once

#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/util/sha256.h"
#include "httplib.h"
#include "nlohmann/json.hpp"

namespace concepttree::vlm_testing {

struct Scripted {
  Scripted(int status = 200, std::string body = "", std::string content_type = "application/json",
           std::string retry_after = "", int delay_ms = 0)
      : status(status), body(std::move(body)), content_type(std::move(content_type)),
        retry_after(std::move(retry_after)), delay_ms(delay_ms) {}
  int status;
  std::string body;
  std::string content_type;
  std::string retry_after;
  int delay_ms;
};

inline std::string Completion(const std::string& content, const std::string& finish = "stop") {
  return nlohmann::json({{"id", "cmpl-1"},
                         {"model", "scripted-vlm"},
                         {"choices", {{{"index", 0}, {"message", {{"role", "assistant"}, {"content", content}}},
                                       {"finish_reason", finish}}}},
                         {"usage", {{"prompt_tokens", 120}, {"completion_tokens", 30}}}})
      .dump();
}

// An HTTP server that answers each POST with the next scripted reply and keeps the requests.
class ScriptedServer {
 public:
  // `fallback`: the answer's content once the script is used up.
  explicit ScriptedServer(std::string fallback) : fallback_(std::move(fallback)) {
    server_.Post("/v1/chat/completions", [this](const httplib::Request& req, httplib::Response& res) {
      Scripted s;
      {
        std::lock_guard<std::mutex> l(mu_);
        requests_.push_back(req);
        if (!script_.empty()) {
          s = script_.front();
          script_.pop_front();
        } else {
          s = {200, Completion(fallback_)};
        }
      }
      if (s.delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(s.delay_ms));
      res.status = s.status;
      if (!s.retry_after.empty()) res.set_header("Retry-After", s.retry_after);
      res.set_content(s.body, s.content_type.c_str());
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    for (int i = 0; i < 500 && !server_.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ~ScriptedServer() {
    server_.stop();
    thread_.join();
  }
  void Then(Scripted s) {
    std::lock_guard<std::mutex> l(mu_);
    script_.push_back(std::move(s));
  }
  std::vector<httplib::Request> requests() {
    std::lock_guard<std::mutex> l(mu_);
    return requests_;
  }
  std::string base_url() const { return absl::StrCat("http://127.0.0.1:", port_, "/v1"); }

 private:
  std::string fallback_;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mu_;
  std::deque<Scripted> script_;
  std::vector<httplib::Request> requests_;
};

// A VLM that knows images: each request is answered with the content registered under the
// SHA-256 of the conversation's last image (HTTP 422 for an image it does not know). Usage, with
// prompt_tokens / completion_tokens reported per request as given.
//
//   ImageKeyedVlm vlm(500, 40);
//   vlm.Answer(util::Sha256Hex(png), R"({"door_open": 1})");
class ImageKeyedVlm {
 public:
  ImageKeyedVlm(int prompt_tokens, int completion_tokens) {
    server_.Post("/v1/chat/completions", [=, this](const httplib::Request& req, httplib::Response& res) {
      const nlohmann::json body = nlohmann::json::parse(req.body);
      std::string url;  // the last image of the conversation (a re-ask ends with text)
      int images = 0;
      for (const auto& m : body["messages"]) {
        if (!m["content"].is_array()) continue;
        for (const auto& part : m["content"])
          if (part.contains("image_url")) url = part["image_url"]["url"], ++images;
      }
      std::string png;
      absl::Base64Unescape(url.substr(url.find(',') + 1), &png);
      std::string content;
      {
        std::lock_guard<std::mutex> l(mu_);
        images_per_request_.push_back(images);
        const auto it = answers_.find(util::Sha256Hex(png));
        if (it == answers_.end()) {
          res.status = 422;
          res.set_content(R"({"error": "unknown image"})", "application/json");
          return;
        }
        content = it->second;
      }
      res.set_content(nlohmann::json({{"model", "image-keyed-vlm"},
                                      {"choices", {{{"message", {{"role", "assistant"}, {"content", content}}},
                                                    {"finish_reason", "stop"}}}},
                                      {"usage", {{"prompt_tokens", prompt_tokens},
                                                 {"completion_tokens", completion_tokens}}}})
                          .dump(),
                      "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    for (int i = 0; i < 500 && !server_.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ~ImageKeyedVlm() {
    server_.stop();
    thread_.join();
  }
  void Answer(const std::string& sha256, const std::string& content) {
    std::lock_guard<std::mutex> l(mu_);
    answers_[sha256] = content;
  }
  // How many images each request carried, in arrival order.
  std::vector<int> images_per_request() {
    std::lock_guard<std::mutex> l(mu_);
    return images_per_request_;
  }
  std::string base_url() const { return absl::StrCat("http://127.0.0.1:", port_, "/v1"); }

 private:
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mu_;
  std::map<std::string, std::string> answers_;
  std::vector<int> images_per_request_;
};

}  // namespace concepttree::vlm_testing
