// The OpenAI-compatible client and the per-image retry loop against a scripted server on
// loopback: every way a real endpoint fails (issue 11 "Bad input"), each with its outcome.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <deque>
#include <mutex>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/vlm/chat_client.h"
#include "common/vlm/image_labeler.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "nlohmann/json.hpp"
#include "tests/vlm/scripted_server.h"

namespace concepttree::vlm {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using vlm_testing::Completion;
using vlm_testing::Scripted;
using vlm_testing::ScriptedServer;

const char kGood[] = R"({"door_open": 1, "cup_visible": 0})";

// A TCP server that reads a request and answers `bytes` raw, then closes (abort: with a reset).
class RawServer {
 public:
  RawServer(std::string bytes, bool reset) : bytes_(std::move(bytes)), reset_(reset) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t n = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    listen(fd_, 8);
    thread_ = std::thread([this] {
      for (int i = 0; i < 8; ++i) {  // bounded: at most 8 connections
        const int c = accept(fd_, nullptr, nullptr);
        if (c < 0) return;
        char buf[65536];
        (void)!read(c, buf, sizeof buf);
        (void)!write(c, bytes_.data(), bytes_.size());
        if (reset_) {
          linger l{1, 0};
          setsockopt(c, SOL_SOCKET, SO_LINGER, &l, sizeof l);
        }
        close(c);
      }
    });
  }
  ~RawServer() {
    shutdown(fd_, SHUT_RDWR);
    close(fd_);
    thread_.join();
  }
  std::string base_url() const { return absl::StrCat("http://127.0.0.1:", port_, "/v1"); }

 private:
  std::string bytes_;
  bool reset_;
  int fd_ = -1;
  int port_ = 0;
  std::thread thread_;
};

const std::vector<ConceptQuestion> kConcepts = {{"door_open", "the fridge door is open"}, {"cup_visible", ""}};
const std::string kPng = std::string("\x89PNG\r\n\x1a\n", 8) + "fake image bytes";

struct Outcome {
  LabelAnswer answer;
  std::vector<double> sleeps;
};

Outcome LabelWith(const std::string& base_url, RetryPolicy policy = {}, int timeout_ms = 2000) {
  ChatClient client({.base_url = base_url, .api_key = "sk-test-secret", .connect_timeout_ms = 2000,
                     .timeout_ms = timeout_ms, .max_reply_bytes = 256 * 1024});
  Outcome r;
  ImageLabeler labeler(&client, "gpt-test", kConcepts, policy, nullptr, [&](double s) { r.sleeps.push_back(s); });
  r.answer = labeler.Label(kPng);
  return r;
}

TEST(ChatClient, SendsTheImageThePromptTheModelAndTheKey) {
  ScriptedServer server(kGood);
  const Outcome r = LabelWith(server.base_url());
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  EXPECT_THAT(r.answer.labels, ElementsAre(1, 0));
  EXPECT_EQ(r.answer.requests, 1);
  EXPECT_EQ(r.answer.prompt_tokens, 120);
  EXPECT_EQ(r.answer.completion_tokens, 30);
  EXPECT_EQ(r.answer.model, "scripted-vlm");
  EXPECT_EQ(r.answer.raw_reply, kGood);
  const auto reqs = server.requests();
  ASSERT_EQ(reqs.size(), 1u);
  EXPECT_EQ(reqs[0].get_header_value("Authorization"), "Bearer sk-test-secret");
  const nlohmann::json body = nlohmann::json::parse(reqs[0].body);
  EXPECT_EQ(body["model"], "gpt-test");
  EXPECT_EQ(body["response_format"]["type"], "json_object");
  EXPECT_EQ(body["temperature"], 0);
  ASSERT_EQ(body["messages"].size(), 2u);
  EXPECT_EQ(body["messages"][0]["role"], "system");
  const nlohmann::json& parts = body["messages"][1]["content"];
  EXPECT_THAT(parts[0]["text"].get<std::string>(), HasSubstr("\"door_open\": the fridge door is open"));
  EXPECT_EQ(parts[1]["image_url"]["url"], "data:image/png;base64," + absl::Base64Escape(kPng));
}

TEST(ChatClient, AnInvalidAnswerIsAskedAgainWithTheReason) {
  ScriptedServer server(kGood);
  server.Then({200, Completion(R"({"door_open": 1})")});
  const Outcome r = LabelWith(server.base_url());
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  EXPECT_EQ(r.answer.requests, 2);
  EXPECT_EQ(r.answer.prompt_tokens, 240);  // both requests counted
  const nlohmann::json retry = nlohmann::json::parse(server.requests()[1].body);
  ASSERT_EQ(retry["messages"].size(), 4u);
  EXPECT_EQ(retry["messages"][2]["role"], "assistant");
  EXPECT_THAT(retry["messages"][3]["content"].get<std::string>(), HasSubstr("rejected: missing concept 'cup_visible'"));
}

// Answers that stay invalid: the window fails with the reason, never filled in.
TEST(ChatClient, AnAnswerThatStaysInvalidFailsWithItsReason) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"{\"door_open\": 1, ", "not valid JSON"},                                      // malformed JSON
      {R"({"door_open": 1})", "missing concept 'cup_visible'"},                       // a missing concept
      {R"({"door_open": 1, "cup_visible": 0, "mug": 1})", "unknown concept 'mug'"},   // an extra one
      {R"({"door_open": 2, "cup_visible": 0})", "'door_open' is 2"},                  // a value of 2
      {R"({"door_open": "yes", "cup_visible": 0})", "'door_open' is \"yes\""},        // "yes"
  };
  for (const auto& [content, reason] : cases) {
    ScriptedServer server(kGood);
    server.Then({200, Completion(content)});
    server.Then({200, Completion(content)});
    const Outcome r = LabelWith(server.base_url());
    EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kInvalidArgument) << content;
    EXPECT_THAT(r.answer.status.message(), HasSubstr(reason));
    EXPECT_TRUE(r.answer.labels.empty());
    EXPECT_EQ(r.answer.requests, 2) << content;  // asked once more with the reason
    EXPECT_EQ(r.answer.raw_reply, content);      // kept to be stored with the failure
  }
}

TEST(ChatClient, JsonInACodeFenceIsAccepted) {
  ScriptedServer server(kGood);
  server.Then({200, Completion("```json\n{\"door_open\": 0, \"cup_visible\": 1}\n```")});
  const Outcome r = LabelWith(server.base_url());
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  EXPECT_THAT(r.answer.labels, ElementsAre(0, 1));
}

TEST(ChatClient, AReplyCutOffByTheTokenLimitIsInvalid) {
  ScriptedServer server(kGood);
  server.Then({200, Completion(R"({"door_open": 1, "cup_visible": 0})", "length")});
  server.Then({200, Completion(R"({"door_open": 1, "cup_visible": 0})", "length")});
  const Outcome r = LabelWith(server.base_url());
  EXPECT_THAT(r.answer.status.message(), HasSubstr("cut off (finish_reason 'length')"));
}

TEST(ChatClient, TransientFailuresAreRetriedWithBackoffAndRetryAfter) {
  ScriptedServer server(kGood);
  server.Then({429, R"({"error": "slow down"})", "application/json", "3"});
  server.Then({500, "internal error", "text/plain"});
  server.Then({200, "<html>proxy error</html>", "text/html"});   // not the API's JSON
  server.Then({200, R"({"id": "x", "choices": []})"});            // an empty choice list
  const Outcome r = LabelWith(server.base_url());
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  EXPECT_EQ(r.answer.requests, 5);
  EXPECT_THAT(r.sleeps, ElementsAre(3.0, 0.5, 1.0, 2.0));  // Retry-After first, then doubling
}

TEST(ChatClient, TransientFailuresEndAfterTheRequestLimit) {
  ScriptedServer server(kGood);
  for (int i = 0; i < 4; ++i) server.Then({503, "busy", "text/plain"});
  const Outcome r = LabelWith(server.base_url(), {.max_requests = 3});
  EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(r.answer.status.message(), HasSubstr("HTTP 503 (after 3 requests)"));
  EXPECT_EQ(r.answer.requests, 3);
}

TEST(ChatClient, ARefusedKeyIsNotRetried) {
  ScriptedServer server(kGood);
  server.Then({401, R"({"error": {"message": "invalid api key"}})"});
  const Outcome r = LabelWith(server.base_url());
  EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_THAT(r.answer.status.message(), HasSubstr("the API key was refused"));
  EXPECT_THAT(std::string(r.answer.status.message()), ::testing::Not(HasSubstr("sk-test-secret")));
  EXPECT_EQ(r.answer.requests, 1);
}

TEST(ChatClient, AServerWithoutJsonModeIsAskedWithoutIt) {
  ScriptedServer server(kGood);
  server.Then({400, R"({"error": {"message": "response_format is not supported"}})"});
  const Outcome r = LabelWith(server.base_url());
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  const auto reqs = server.requests();
  ASSERT_EQ(reqs.size(), 2u);
  EXPECT_FALSE(nlohmann::json::parse(reqs[1].body).contains("response_format"));
}

TEST(ChatClient, AHugeReplyIsRefused) {
  ScriptedServer server(kGood);
  server.Then({200, Completion(std::string(300 * 1024, 'x'))});
  const Outcome r = LabelWith(server.base_url());
  EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(r.answer.status.message(), HasSubstr("longer than 262144 bytes"));
  EXPECT_EQ(r.answer.requests, 1);
}

TEST(ChatClient, AReplySlowerThanTheTimeoutIsRetried) {
  ScriptedServer server(kGood);
  server.Then({200, Completion(kGood), "application/json", "", 1500});
  const Outcome r = LabelWith(server.base_url(), {}, /*timeout_ms=*/300);
  ASSERT_TRUE(r.answer.status.ok()) << r.answer.status;
  EXPECT_EQ(r.answer.requests, 2);
  EXPECT_THAT(r.sleeps, ElementsAre(0.5));
}

TEST(ChatClient, AConnectionResetAndAReplyCutMidStreamAreTransient) {
  {
    RawServer reset("", /*reset=*/true);
    const Outcome r = LabelWith(reset.base_url(), {.max_requests = 2});
    EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kUnavailable) << r.answer.status;
    EXPECT_EQ(r.answer.requests, 2);
  }
  {
    const std::string body = Completion(kGood);
    RawServer cut(absl::StrCat("HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: ", body.size(),
                               "\r\n\r\n", body.substr(0, body.size() / 2)),
                  /*reset=*/false);
    const Outcome r = LabelWith(cut.base_url(), {.max_requests = 2});
    EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kUnavailable) << r.answer.status;
    EXPECT_EQ(r.answer.requests, 2);
    EXPECT_TRUE(r.answer.labels.empty());
  }
}

TEST(ChatClient, NoServerListeningIsTransient) {
  const Outcome r = LabelWith("http://127.0.0.1:1/v1", {.max_requests = 2});
  EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(r.answer.status.message(), HasSubstr("127.0.0.1:1"));
}

TEST(ChatClient, ABadBaseUrlIsNamed) {
  EXPECT_THAT(ValidateBaseUrl("ftp://x/v1").message(), HasSubstr("must start with http:// or https://"));
  EXPECT_THAT(ValidateBaseUrl("http:///v1").message(), HasSubstr("names no host"));
  EXPECT_THAT(ValidateBaseUrl("http://a b/v1").message(), HasSubstr("the host holds ' '"));
  EXPECT_THAT(ValidateBaseUrl("http://h/v1?x=1").message(), HasSubstr("query"));
  EXPECT_TRUE(ValidateBaseUrl("https://api.openai.com/v1/").ok());
  const Outcome r = LabelWith("ftp://x");
  EXPECT_EQ(r.answer.status.code(), absl::StatusCode::kInvalidArgument);
}

TEST(ChatClient, AdmissionEndsTheImage) {
  ScriptedServer server(kGood);
  ChatClient client({.base_url = server.base_url()});
  ImageLabeler labeler(&client, "m", kConcepts, {}, [] { return absl::ResourceExhaustedError("request budget spent"); });
  const LabelAnswer a = labeler.Label(kPng);
  EXPECT_THAT(a.status.message(), HasSubstr("request budget spent"));
  EXPECT_EQ(a.requests, 0);
  EXPECT_TRUE(server.requests().empty());
}

}  // namespace
}  // namespace concepttree::vlm
