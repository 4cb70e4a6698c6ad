// TrainerEngine's bounds: a full queue refuses new jobs with RESOURCE_EXHAUSTED, and the jobs
// it keeps for Get / Watch stay bounded (the oldest ended ones are forgotten first).
#include "services/trainer/trainer_core.h"

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;

// A backend whose every job blocks in its first store call until released, then fails
// (no concept set): enough to hold the worker and to end jobs fast.
struct GatedBackend {
  std::mutex mu;
  std::condition_variable cv;
  bool open = false;
  TrainerBackend Make() {
    TrainerBackend b;
    b.get_skill_library = [this](const std::string&) -> absl::StatusOr<v1::SkillLibrary> {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return open; });
      return absl::NotFoundError("no library");
    };
    b.get_concept_set = [](const std::string&) -> absl::StatusOr<v1::ConceptSet> {
      return absl::NotFoundError("no concept set");
    };
    return b;
  }
  void Open() {
    {
      std::lock_guard<std::mutex> lock(mu);
      open = true;
    }
    cv.notify_all();
  }
};

v1::StartTrainingRequest Request() {
  v1::StartTrainingRequest r;
  r.set_task("heat-bread");
  return r;
}

bool WaitEnded(TrainerEngine& engine, const std::string& id) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until) {
    auto j = engine.Get(id);
    if (j.ok() && (j->state() == v1::JOB_STATE_FAILED || j->state() == v1::JOB_STATE_SUCCEEDED)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

TEST(TrainerEngine, AFullQueueRefusesNewJobs) {
  GatedBackend backend;
  TrainerEngine engine(backend.Make());
  auto first = engine.Start(Request());
  ASSERT_TRUE(first.ok()) << first.status();
  // Wait until the worker holds the first job, then fill the queue.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (engine.Get(first->job_id())->state() == v1::JOB_STATE_QUEUED && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  for (size_t i = 0; i < TrainerEngine::kMaxQueuedJobs; ++i) ASSERT_TRUE(engine.Start(Request()).ok()) << i;
  auto refused = engine.Start(Request());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("already queued"));
  backend.Open();
  EXPECT_TRUE(WaitEnded(engine, first->job_id()));
  engine.Stop();
}

TEST(TrainerEngine, KeptJobsAreBounded) {
  GatedBackend backend;
  backend.Open();
  TrainerEngine engine(backend.Make());
  std::string oldest, last;
  for (size_t i = 0; i < TrainerEngine::kMaxKeptJobs + 20; ++i) {
    auto j = engine.Start(Request());
    ASSERT_TRUE(j.ok()) << j.status();
    if (i == 0) oldest = j->job_id();
    last = j->job_id();
    ASSERT_TRUE(WaitEnded(engine, last)) << i;
  }
  EXPECT_EQ(engine.Get(oldest).status().code(), absl::StatusCode::kNotFound) << "the oldest ended job is forgotten";
  auto kept = engine.Get(last);
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(kept->state(), v1::JOB_STATE_FAILED);
  EXPECT_THAT(kept->error(), HasSubstr("no concept set"));
  engine.Stop();
}

// The encoder's options are checked when the job is asked for, each refusal naming its field.
TEST(TrainerEngine, RefusesEncoderOptionsThatCannotBuildAnEncoder) {
  GatedBackend backend;
  backend.Open();
  TrainerEngine engine(backend.Make());
  auto refused = [&](const std::function<void(v1::StartTrainingRequest*)>& change) {
    v1::StartTrainingRequest r = Request();
    change(&r);
    auto job = engine.Start(r);
    EXPECT_EQ(job.status().code(), absl::StatusCode::kInvalidArgument) << r.DebugString();
    return std::string(job.status().message());
  };
  EXPECT_THAT(refused([](auto* r) { r->set_onnx_input_size(448); }), HasSubstr("are for encoder ENCODER_KIND_ONNX"));
  EXPECT_THAT(refused([](auto* r) {
                r->set_encoder(v1::ENCODER_KIND_ONNX);
                r->set_onnx_model_path("m.onnx");
                r->set_onnx_input_size(5000);
              }),
              HasSubstr("onnx_input_size must be 0 (the default) or in [8, 4096], got 5000"));
  EXPECT_THAT(refused([](auto* r) {
                r->set_encoder(v1::ENCODER_KIND_ONNX);
                r->set_onnx_model_path("m.onnx");
                r->add_onnx_extra_input_sizes(4);
              }),
              HasSubstr("onnx_extra_input_sizes must each be in [8, 4096], got 4"));
  EXPECT_THAT(refused([](auto* r) { r->set_encoder(v1::ENCODER_KIND_ONNX); }), HasSubstr("needs onnx_model_path"));
  EXPECT_THAT(refused([](auto* r) { r->set_onnx_model_path("m.onnx"); }),
              HasSubstr("are for encoder ENCODER_KIND_ONNX; the encoder is unset or classic"));
  EXPECT_THAT(refused([](auto* r) { r->set_encoder(static_cast<v1::EncoderKind>(9)); }), HasSubstr("unknown encoder 9"));
}

}  // namespace
}  // namespace concepttree::services
