// The labeler service end to end: store and labeler as subprocesses on loopback, a scripted
// OpenAI-compatible VLM in the test. Each window's answer (or failure) is stored with its cost,
// the labels reach every frame of the window, the cache answers a repeated image, the budget
// and a refused key end a job, and a labeler killed mid-job finishes on a rerun with every
// window labelled exactly once (issue 11).
#include <signal.h>

#include <atomic>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/util/sha256.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "nlohmann/json.hpp"
#include "services/common/rpc.h"
#include "tests/services/local_stack.h"

namespace concepttree {
namespace {

using services::Call;
using services::MakeChannel;
using testing::LocalStack;
using Store = v1::StoreService::StubInterface;

constexpr char kTask[] = "label-test";

std::string Png(const std::string& content) { return std::string("\x89PNG\r\n\x1a\n", 8) + content; }

// A VLM that answers from the image: "door" in the image's text -> door_open 1; an image whose
// text holds "garbled" always gets an invalid answer. Every request is counted per image.
class ScriptedVlm {
 public:
  explicit ScriptedVlm(int delay_ms = 0) : delay_ms_(delay_ms) {
    server_.Post("/v1/chat/completions", [this](const httplib::Request& req, httplib::Response& res) {
      if (req.get_header_value("Authorization") != "Bearer test-key") {
        res.status = 401;
        res.set_content(R"({"error": "bad key"})", "application/json");
        return;
      }
      const nlohmann::json body = nlohmann::json::parse(req.body);
      std::string url = body["messages"][1]["content"][1]["image_url"]["url"];
      std::string png;
      absl::Base64Unescape(url.substr(url.find(',') + 1), &png);
      {
        std::lock_guard<std::mutex> l(mu_);
        ++requests_[util::Sha256Hex(png)];
      }
      if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
      const std::string content = absl::StrContains(png, "garbled")
                                      ? R"({"door_open": "maybe"})"
                                      : absl::StrCat(R"({"door_open": )", absl::StrContains(png, "door") ? 1 : 0,
                                                     R"(, "cup_visible": 1})");
      res.set_content(nlohmann::json({{"model", "scripted"},
                                      {"choices", {{{"message", {{"role", "assistant"}, {"content", content}}},
                                                    {"finish_reason", "stop"}}}},
                                      {"usage", {{"prompt_tokens", 100}, {"completion_tokens", 10}}}})
                          .dump(),
                      "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    for (int i = 0; i < 500 && !server_.is_running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ~ScriptedVlm() {
    server_.stop();
    thread_.join();
  }
  std::string base_url() const { return absl::StrCat("http://127.0.0.1:", port_, "/v1"); }
  std::map<std::string, int> requests() {
    std::lock_guard<std::mutex> l(mu_);
    return requests_;
  }

 private:
  int delay_ms_;
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mu_;
  std::map<std::string, int> requests_;
};

class LabelerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto s = LocalStack::Start({"store", "labeler"});
    ASSERT_TRUE(s.ok()) << s.status();
    stack_ = *std::move(s);
    store_ = v1::StoreService::NewStub(MakeChannel(stack_->Address("store")));
    v1::PutConceptSetRequest cs;
    cs.mutable_concept_set()->set_task(kTask);
    cs.mutable_concept_set()->add_concepts()->set_name("door_open");
    cs.mutable_concept_set()->add_concepts()->set_name("cup_visible");
    ASSERT_TRUE(Call("PutConceptSet", 5000, *store_, &Store::PutConceptSet, cs).ok());
    v1::FreezeConceptSetRequest fr;
    fr.set_task(kTask);
    fr.set_version(1);
    ASSERT_TRUE(Call("FreezeConceptSet", 5000, *store_, &Store::FreezeConceptSet, fr).ok());
  }

  // An episode of `windows` windows of 3 frames; window w's first image says `texts[w]`.
  void AddEpisode(const std::string& id, const std::vector<std::string>& texts) {
    v1::CreateEpisodeRequest ce;
    ce.mutable_episode()->set_episode_id(id);
    ce.mutable_episode()->set_task(kTask);
    ce.mutable_episode()->set_split("train");
    ASSERT_TRUE(Call("CreateEpisode", 5000, *store_, &Store::CreateEpisode, ce).ok());
    int64_t seq = 0;
    for (size_t w = 0; w < texts.size(); ++w)
      for (int i = 0; i < 3; ++i) {
        v1::PutFrameRequest pf;
        v1::Frame& f = *pf.mutable_frame();
        f.set_episode_id(id);
        f.set_sequence(seq++);
        f.set_encoding(v1::IMAGE_ENCODING_PNG);
        f.set_image(Png(i == 0 ? texts[w] : absl::StrCat(texts[w], " later ", i)));
        f.set_step(static_cast<int>(w));
        f.set_window_index(i);
        ASSERT_TRUE(Call("PutFrame", 5000, *store_, &Store::PutFrame, pf).ok());
      }
  }

  v1::StartLabelingRequest Request(const ScriptedVlm& vlm) {
    v1::StartLabelingRequest r;
    r.set_task(kTask);
    r.mutable_endpoint()->set_base_url(vlm.base_url());
    r.mutable_endpoint()->set_model("scripted-vlm");
    r.mutable_endpoint()->set_api_key("test-key");
    r.mutable_endpoint()->set_timeout_ms(5000);
    r.set_requests_per_second(100);
    return r;
  }

  // Starts a job and watches it to its end.
  absl::StatusOr<v1::LabelingJob> RunJob(const v1::StartLabelingRequest& req) {
    auto labeler = v1::LabelerService::NewStub(MakeChannel(stack_->Address("labeler")));
    ASSIGN_OR_RETURN(v1::StartLabelingResponse started,
                     Call("StartLabeling", 5000, *labeler, &v1::LabelerService::StubInterface::StartLabeling, req));
    grpc::ClientContext ctx;
    services::SetDeadline(&ctx, 60000);
    v1::WatchLabelingRequest w;
    w.set_job_id(started.job().job_id());
    auto reader = labeler->WatchLabeling(&ctx, w);
    v1::LabelingJob last = started.job();
    RETURN_IF_ERROR(services::ReadStream<v1::WatchLabelingResponse>("WatchLabeling", &ctx, reader.get(),
                                                                    [&](const v1::WatchLabelingResponse& r) {
                                                                      last = r.job();
                                                                      return true;
                                                                    }));
    return last;
  }

  std::vector<v1::LabelAnswer> Answers(const std::string& episode) {
    v1::ListLabelAnswersRequest r;
    r.set_episode_id(episode);
    auto a = Call("ListLabelAnswers", 5000, *store_, &Store::ListLabelAnswers, r);
    EXPECT_TRUE(a.ok()) << a.status();
    return a.ok() ? std::vector<v1::LabelAnswer>(a->answers().begin(), a->answers().end())
                  : std::vector<v1::LabelAnswer>{};
  }

  std::vector<v1::Label> Labels(const std::string& episode) {
    v1::ListLabelsRequest r;
    r.set_episode_id(episode);
    r.set_annotator("vlm");
    auto l = Call("ListLabels", 5000, *store_, &Store::ListLabels, r);
    EXPECT_TRUE(l.ok()) << l.status();
    return l.ok() ? std::vector<v1::Label>(l->labels().begin(), l->labels().end()) : std::vector<v1::Label>{};
  }

  std::unique_ptr<LocalStack> stack_;
  std::unique_ptr<Store> store_;
};

TEST_F(LabelerTest, EveryWindowGetsItsAnswerOrItsReason) {
  AddEpisode("ep-1", {"door open", "door still", "garbled view"});
  ScriptedVlm vlm;
  auto job = RunJob(Request(vlm));
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), v1::LABELING_STATE_FAILED);  // a window is left unlabelled
  EXPECT_EQ(job->windows_total(), 3);
  EXPECT_EQ(job->windows_labelled(), 2);
  EXPECT_EQ(job->windows_failed(), 1);
  EXPECT_EQ(job->requests(), 4);  // the garbled window is asked again once, with the reason
  EXPECT_EQ(job->prompt_tokens(), 400);
  EXPECT_EQ(job->concept_set_version(), 1);
  EXPECT_TRUE(job->request().endpoint().api_key().empty());  // the key is never returned
  ASSERT_EQ(job->failures_size(), 1);
  EXPECT_EQ(job->failures(0).step(), 2);
  EXPECT_THAT(job->failures(0).reason(), ::testing::HasSubstr("'door_open' is \"maybe\""));

  const auto answers = Answers("ep-1");
  ASSERT_EQ(answers.size(), 3u);
  int ok = 0;
  for (const v1::LabelAnswer& a : answers) {
    ok += a.ok();
    EXPECT_EQ(a.model(), "scripted-vlm");
    EXPECT_EQ(a.prompt_version(), "ct-label-v1");
    EXPECT_GT(a.latency_ms(), 0);
    EXPECT_FALSE(a.raw_reply().empty());
    if (a.step() == 2) {
      EXPECT_FALSE(a.ok());
      EXPECT_EQ(a.requests(), 2);
    }
  }
  EXPECT_EQ(ok, 2);
  // Labels: both labelled windows, 3 frames each, 2 concepts; window 0 says door_open.
  const auto labels = Labels("ep-1");
  EXPECT_EQ(labels.size(), 12u);
  for (const v1::Label& l : labels) {
    if (l.concept_name() == "cup_visible") {
      EXPECT_EQ(l.value(), 1);
    }
  }

  // A rerun asks only the window without an answer; the same image in a new episode comes
  // from the cache.
  AddEpisode("ep-2", {"door open"});
  auto again = RunJob(Request(vlm));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->windows_already_labelled(), 2);
  EXPECT_EQ(again->windows_total(), 2);  // ep-1 step 2, ep-2 step 0
  EXPECT_EQ(again->cache_hits(), 1);
  EXPECT_EQ(vlm.requests()[util::Sha256Hex(Png("door open"))], 1);  // asked once in all
}

TEST_F(LabelerTest, AKilledLabelerFinishesOnARerunWithEveryWindowLabelledOnce) {
  std::vector<std::string> texts;
  for (int w = 0; w < 8; ++w) texts.push_back(absl::StrCat("door window ", w));
  AddEpisode("ep-k", texts);
  ScriptedVlm vlm(/*delay_ms=*/300);
  v1::StartLabelingRequest req = Request(vlm);
  req.set_concurrency(1);
  auto labeler = v1::LabelerService::NewStub(MakeChannel(stack_->Address("labeler")));
  ASSERT_TRUE(Call("StartLabeling", 5000, *labeler, &v1::LabelerService::StubInterface::StartLabeling, req).ok());
  // Kill it once some answers are stored (bounded wait).
  for (int i = 0; i < 100 && Answers("ep-k").size() < 3; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  stack_->Kill("labeler");
  const size_t before = Answers("ep-k").size();
  ASSERT_GE(before, 3u);
  ASSERT_LT(before, 8u);
  ASSERT_TRUE(stack_->Restart("labeler").ok());
  auto job = RunJob(req);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), v1::LABELING_STATE_SUCCEEDED) << job->error();
  EXPECT_EQ(job->windows_already_labelled(), static_cast<int>(before));
  std::map<int, int> per_window;
  for (const v1::LabelAnswer& a : Answers("ep-k")) per_window[a.step()] += a.ok();
  ASSERT_EQ(per_window.size(), 8u);
  for (const auto& [step, n] : per_window) EXPECT_EQ(n, 1) << "window " << step;
  EXPECT_EQ(Labels("ep-k").size(), 8u * 3 * 2);
  // At most the one request in flight at the kill was asked twice.
  int asked_twice = 0;
  for (const auto& [sha, n] : vlm.requests()) asked_twice += n > 1;
  EXPECT_LE(asked_twice, 1);
}

TEST_F(LabelerTest, TheBudgetAndARefusedKeyEndTheJob) {
  AddEpisode("ep-b", {"door a", "door b", "door c", "door d"});
  ScriptedVlm vlm;
  v1::StartLabelingRequest req = Request(vlm);
  req.set_concurrency(1);
  req.set_max_requests(2);
  auto job = RunJob(req);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), v1::LABELING_STATE_FAILED);
  EXPECT_EQ(job->windows_labelled(), 2);
  EXPECT_EQ(job->requests(), 2);
  EXPECT_THAT(job->error(), ::testing::HasSubstr("request budget (2) is spent"));
  EXPECT_EQ(Answers("ep-b").size(), 2u);  // nothing stored for the windows not asked

  req.set_max_requests(0);
  req.mutable_endpoint()->set_api_key("wrong-key");
  auto refused = RunJob(req);
  ASSERT_TRUE(refused.ok()) << refused.status();
  EXPECT_EQ(refused->state(), v1::LABELING_STATE_FAILED);
  EXPECT_THAT(refused->error(), ::testing::HasSubstr("refused the API key"));
  EXPECT_EQ(refused->requests(), 1);
  EXPECT_THAT(stack_->Log("labeler"), ::testing::Not(::testing::HasSubstr("wrong-key")));
  EXPECT_THAT(stack_->Log("labeler"), ::testing::Not(::testing::HasSubstr("test-key")));
}

TEST_F(LabelerTest, BadRequestsAreRefusedByName) {
  ScriptedVlm vlm;
  auto labeler = v1::LabelerService::NewStub(MakeChannel(stack_->Address("labeler")));
  const auto refused = [&](const std::function<void(v1::StartLabelingRequest&)>& change) {
    v1::StartLabelingRequest r = Request(vlm);
    change(r);
    auto s = Call("StartLabeling", 5000, *labeler, &v1::LabelerService::StubInterface::StartLabeling, r);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(s.status().message());
  };
  EXPECT_THAT(refused([](auto& r) { r.clear_task(); }), ::testing::HasSubstr("task is required"));
  EXPECT_THAT(refused([](auto& r) { r.mutable_endpoint()->set_base_url("ftp://x"); }), ::testing::HasSubstr("http://"));
  EXPECT_THAT(refused([](auto& r) { r.mutable_endpoint()->clear_model(); }), ::testing::HasSubstr("endpoint.model"));
  EXPECT_THAT(refused([](auto& r) { r.set_concurrency(99); }), ::testing::HasSubstr("concurrency must be in [0, 16]"));
  EXPECT_THAT(refused([](auto& r) { r.set_requests_per_second(-1); }), ::testing::HasSubstr("requests_per_second"));
  EXPECT_THAT(refused([](auto& r) { r.set_max_requests(-5); }), ::testing::HasSubstr("max_requests"));
  // An episode of another task, a task without a frozen concept set: the job fails and says why.
  v1::StartLabelingRequest r = Request(vlm);
  r.set_task("no-such-task");
  auto job = RunJob(r);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), v1::LABELING_STATE_FAILED);
  EXPECT_THAT(job->error(), ::testing::HasSubstr("no-such-task"));
  v1::GetLabelingRequest g;
  g.set_job_id("nope");
  EXPECT_EQ(Call("GetLabeling", 5000, *labeler, &v1::LabelerService::StubInterface::GetLabeling, g).status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace concepttree
