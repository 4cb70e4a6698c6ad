// The simulated Panda cell without any service: skills as scene transitions played over
// their 100-frame skills with 50-frame windows, frame tagging, preconditions, faults, cancel and e-stop, and
// pixels identical to sim::Kitchen's decision frames.
#include "services/sim_controller/sim_cell.h"

#include <map>
#include <mutex>

#include "common/sim/episode.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::simctl {
namespace {

using ::testing::HasSubstr;

struct Captured {
  std::mutex mu;
  std::vector<CameraFrame> frames;  // metadata; pixels only of decision frames
  void Add(CameraFrame f) {
    std::lock_guard<std::mutex> lock(mu);
    if (f.window_index != 0) f.rgb.release();
    frames.push_back(std::move(f));
  }
};

std::unique_ptr<SimCell> MakeCell(Captured* cap, FaultSpec fault = {}, uint64_t seed = 3) {
  SimCellOptions o;
  o.task = "heat-bread";
  o.split = sim::Split::kTest;
  o.seed = seed;
  o.fps = 20000;  // no waiting
  o.idle_fps = 0;
  o.fault = fault;
  auto cell = SimCell::Create(o, [cap](CameraFrame f) { cap->Add(std::move(f)); });
  EXPECT_TRUE(cell.ok()) << cell.status();
  return std::move(*cell);
}

v1::EpisodeBegin Begin(const std::string& id, uint64_t seed = 3) {
  v1::EpisodeBegin b;
  b.set_episode_id(id);
  b.set_task("heat-bread");
  b.set_seed(seed);
  return b;
}

v1::SkillCommand Command(const std::string& skill, int step, const std::string& episode = "ep") {
  v1::SkillCommand c;
  c.set_command_id("c" + std::to_string(step));
  c.set_skill(skill);
  c.set_step(step);
  c.set_episode_id(episode);
  return c;
}

const auto kNoStop = [] { return std::string(); };
const auto kNoProgress = [](double) {};

TEST(SimCell, ExpertSequenceReachesTheGoalWithTaggedWindows) {
  Captured cap;
  auto cell = MakeCell(&cap);
  const v1::EpisodeReady ready = cell->BeginEpisode(Begin("ep"));
  ASSERT_TRUE(ready.ok());
  EXPECT_TRUE(ready.at_observation_pose());
  const auto& expert = sim::GetTask("heat-bread").expert_sequence;
  std::vector<int64_t> obs = {ready.observation_sequence()};
  for (size_t k = 0; k < expert.size(); ++k) {
    std::vector<double> progress;
    const SkillOutcome o = cell->Execute(Command(expert[k], static_cast<int>(k)), kNoStop,
                                         [&](double p) { progress.push_back(p); });
    ASSERT_EQ(o.state, v1::COMMAND_STATE_SUCCEEDED) << expert[k] << ": " << o.reason;
    EXPECT_TRUE(o.at_observation_pose);
    EXPECT_EQ(o.task_complete, k + 1 == expert.size());
    EXPECT_FALSE(progress.empty());
    obs.push_back(o.observation_sequence);
  }
  // Every window k holds frames 0..49 tagged (ep, k); sequences increase by one.
  // The whole skill plays (sim::kSkillFrames): the frames after each window go out untagged,
  // as does the observation frame after the goal.
  std::map<int, std::vector<int>> windows;
  int64_t seq = 0;
  size_t untagged = 0;
  for (const auto& f : cap.frames) {
    EXPECT_EQ(f.sequence, seq + 1);
    seq = f.sequence;
    if (!f.episode_id.empty()) windows[f.step].push_back(f.window_index);
    if (f.episode_id.empty()) {
      ++untagged;
      EXPECT_EQ(f.step, -1);
      EXPECT_EQ(f.window_index, -1);
    }
  }
  EXPECT_EQ(untagged, expert.size() * (sim::kSkillFrames - sim::kWindowFrames) + 1);
  ASSERT_EQ(windows.size(), expert.size());
  for (const auto& [step, idx] : windows) {
    ASSERT_EQ(idx.size(), 50u) << "step " << step;
    for (int i = 0; i < 50; ++i) EXPECT_EQ(idx[i], i);
  }
  // The decision frame of each step is the reported observation frame.
  for (size_t k = 0; k < expert.size(); ++k) {
    const CameraFrame& f = cap.frames[obs[k] - 1];
    EXPECT_EQ(f.step, static_cast<int>(k));
    EXPECT_EQ(f.window_index, 0);
  }
  EXPECT_EQ(cap.frames[obs.back() - 1].episode_id, "") << "after the goal no next window";
}

TEST(SimCell, DecisionFramesMatchTheKitchen) {
  Captured cap;
  auto cell = MakeCell(&cap);
  cell->BeginEpisode(Begin("ep"));
  sim::EpisodeOptions eo;
  eo.frames = sim::FrameStorage::kNone;
  eo.labels = false;
  eo.similarity = false;
  auto kitchen = sim::Kitchen::Create("heat-bread", sim::Split::kTest, 3, eo);
  ASSERT_TRUE(kitchen.ok());
  const cv::Mat k0 = (*kitchen)->Observe();
  ASSERT_EQ(cv::norm(cap.frames[0].rgb, k0, cv::NORM_INF), 0) << "frame 0 of window 0";
  ASSERT_TRUE((*kitchen)->Execute("open(microwave)").ok());
  const SkillOutcome o = cell->Execute(Command("open(microwave)", 0), kNoStop, kNoProgress);
  ASSERT_EQ(o.state, v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_EQ(cv::norm(cap.frames[o.observation_sequence - 1].rgb, (*kitchen)->Observe(), cv::NORM_INF), 0)
      << "frame 0 of window 1";
  const sim::ConceptTruth t = cell->DecisionTruth();
  EXPECT_EQ(t, (*kitchen)->Truth());
}

TEST(SimCell, UnmetPreconditionAbortsWithTheReasonAndNothingMoves) {
  Captured cap;
  auto cell = MakeCell(&cap);
  cell->BeginEpisode(Begin("ep"));
  const size_t frames = cap.frames.size();
  const std::string before = cell->StateString();
  const SkillOutcome o = cell->Execute(Command("move(bread, microwave)", 0), kNoStop, kNoProgress);
  EXPECT_EQ(o.state, v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(o.reason, HasSubstr("the microwave door is closed"));
  EXPECT_TRUE(o.at_observation_pose);
  EXPECT_EQ(cell->StateString(), before);
  EXPECT_EQ(cap.frames.size(), frames);
  EXPECT_EQ(cell->Execute(Command("fly(bread)", 0), kNoStop, kNoProgress).state, v1::COMMAND_STATE_ABORTED);
}

TEST(SimCell, AbortFaultHitsTheSelectedStep) {
  Captured cap;
  FaultSpec fault = *ParseFault("abort_skill", 1);
  auto cell = MakeCell(&cap, fault);
  cell->BeginEpisode(Begin("ep"));
  EXPECT_EQ(cell->Execute(Command("open(microwave)", 0), kNoStop, kNoProgress).state, v1::COMMAND_STATE_SUCCEEDED);
  const std::string before = cell->StateString();
  const SkillOutcome o = cell->Execute(Command("move(bread, microwave)", 1), kNoStop, kNoProgress);
  EXPECT_EQ(o.state, v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(o.reason, HasSubstr("fault injection: abort_skill at step 1"));
  EXPECT_TRUE(o.at_observation_pose);
  EXPECT_GT(o.observation_sequence, 0);
  EXPECT_EQ(cell->StateString(), before) << "the effect did not happen";
}

TEST(SimCell, SlowSkillRunsPastItsDeadlineAndAborts) {
  Captured cap;
  FaultSpec fault = *ParseFault("slow_skill", 0);
  fault.slow_factor = 2000;  // 20000 fps / 2000 = one frame per 100 ms
  auto cell = MakeCell(&cap, fault);
  cell->BeginEpisode(Begin("ep"));
  v1::SkillCommand c = Command("open(microwave)", 0);
  const auto deadline = std::chrono::system_clock::now() + std::chrono::milliseconds(150);
  const int64_t ns = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline.time_since_epoch()).count();
  c.mutable_deadline()->set_seconds(ns / 1000000000);
  c.mutable_deadline()->set_nanos(static_cast<int32_t>(ns % 1000000000));
  const SkillOutcome o = cell->Execute(c, kNoStop, kNoProgress);
  EXPECT_EQ(o.state, v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(o.reason, HasSubstr("deadline exceeded at frame"));
  EXPECT_TRUE(o.at_observation_pose);
}

TEST(SimCell, DropStreamStopsTheCamera) {
  Captured cap;
  auto cell = MakeCell(&cap, *ParseFault("drop_stream", 0));
  cell->BeginEpisode(Begin("ep"));
  const SkillOutcome o = cell->Execute(Command("open(microwave)", 0), kNoStop, kNoProgress);
  EXPECT_EQ(o.state, v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_EQ(static_cast<int64_t>(cap.frames.size()), o.observation_sequence - 1)
      << "the observation frame never left the camera";
  EXPECT_FALSE(ParseFault("explode", 0).ok());
}

TEST(SimCell, CancelAndEStop) {
  Captured cap;
  auto cell = MakeCell(&cap);
  cell->BeginEpisode(Begin("ep"));
  int polls = 0;
  const SkillOutcome c = cell->Execute(Command("open(microwave)", 0),
                                       [&] { return ++polls > 20 ? std::string("canceled: test") : std::string(); },
                                       kNoProgress);
  EXPECT_EQ(c.state, v1::COMMAND_STATE_CANCELED);
  EXPECT_TRUE(c.at_observation_pose);
  EXPECT_TRUE(cell->AtObservationPose());

  cell->EStop("stop");
  EXPECT_FALSE(cell->AtObservationPose());
  const SkillOutcome e = cell->Execute(Command("open(microwave)", 0), kNoStop, kNoProgress);
  EXPECT_EQ(e.state, v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(e.reason, HasSubstr("e-stop"));
  // A new episode resets the cell.
  ASSERT_TRUE(cell->BeginEpisode(Begin("ep2")).ok());
  EXPECT_TRUE(cell->AtObservationPose());
  EXPECT_EQ(cell->Execute(Command("open(microwave)", 0, "ep2"), kNoStop, kNoProgress).state,
            v1::COMMAND_STATE_SUCCEEDED);
  // Another task is refused.
  v1::EpisodeBegin other = Begin("ep3");
  other.set_task("cola");
  const v1::EpisodeReady r = cell->BeginEpisode(other);
  EXPECT_FALSE(r.ok());
  EXPECT_THAT(r.reason(), HasSubstr("runs task 'heat-bread'"));
}

}  // namespace
}  // namespace concepttree::simctl
