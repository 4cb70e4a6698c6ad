// GatewayCore without gRPC: fake peers (store, ingest, policy) and a fake controller on a
// fake link. Sessions, the command table's guarantees, e-stop, episode modes, pause/step,
// deadlines and the event stream.
#include "services/gateway/gateway_core.h"

#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <set>
#include <filesystem>
#include <thread>

#include <stdlib.h>

#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/gateway/gateway_fakes.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;
using testing::FakePeers;
using testing::WaitFor;
using testing::Clock;

class FakeLink : public ControllerLink {
 public:
  bool Send(const v1::GatewayMessage& m, bool urgent) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return false;
    if (urgent)
      inbox_.push_front(m);
    else
      inbox_.push_back(m);
    all_.push_back(m);
    return true;
  }
  void Close(const absl::Status& s) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!closed_) close_status_ = s;
    closed_ = true;
  }
  std::optional<v1::GatewayMessage> Pop() {
    std::lock_guard<std::mutex> lock(mu_);
    if (inbox_.empty()) return std::nullopt;
    auto m = inbox_.front();
    inbox_.pop_front();
    return m;
  }
  std::vector<v1::GatewayMessage> All() {
    std::lock_guard<std::mutex> lock(mu_);
    return all_;
  }
  std::vector<v1::SkillCommand> Commands() {
    std::vector<v1::SkillCommand> out;
    for (const auto& m : All())
      if (m.has_command()) out.push_back(m.command());
    return out;
  }
  bool closed() {
    std::lock_guard<std::mutex> lock(mu_);
    return closed_;
  }
  absl::Status close_status() {
    std::lock_guard<std::mutex> lock(mu_);
    return close_status_;
  }

 private:
  std::mutex mu_;
  std::deque<v1::GatewayMessage> inbox_;
  std::vector<v1::GatewayMessage> all_;
  bool closed_ = false;
  absl::Status close_status_;
};

// Behaviour of the fake controller.
struct ControllerScript {
  int execute_ms = 5;                  // time per skill
  bool finish = true;                  // false: never reports a final state
  bool answer_cancel = true;           // CANCELED on a cancel
  bool heartbeat = true;
  std::string complete_after_skill;    // SUCCEEDED with task_complete after this skill
  std::set<std::string> abort_skills;  // ABORTED with a reason
};

class FakeController {
 public:
  FakeController(GatewayCore* core, std::string robot, std::vector<std::string> skills, ControllerScript script = {})
      : core_(core), link_(std::make_shared<FakeLink>()), script_(std::move(script)) {
    v1::RegisterController reg;
    reg.set_robot_id(robot);
    for (const auto& s : skills) reg.add_skills(s);
    reg.set_heartbeat_ms(20);
    auto s = core_->Register(reg, link_);
    EXPECT_TRUE(s.ok()) << s.status();
    if (s.ok()) session_ = *s;
    thread_ = std::thread([this] { Loop(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
  }
  FakeLink* link() { return link_.get(); }
  const std::string& session() const { return session_; }
  void Silence() { silent_ = true; }

 private:
  void Send(const v1::ControllerMessage& m) {
    if (!silent_) (void)core_->OnMessage(session_, m);
  }
  void Update(const std::string& id, v1::CommandState st, const std::string& reason = "", bool complete = false) {
    v1::ControllerMessage m;
    m.mutable_update()->set_command_id(id);
    m.mutable_update()->set_state(st);
    m.mutable_update()->set_reason(reason);
    m.mutable_update()->set_at_observation_pose(true);
    m.mutable_update()->set_task_complete(complete);
    Send(m);
  }
  void Loop() {
    auto next_beat = Clock::now();
    std::optional<v1::SkillCommand> running;
    Clock::time_point done_at;
    while (!stop_) {
      if (script_.heartbeat && Clock::now() >= next_beat) {
        v1::ControllerMessage hb;
        hb.mutable_heartbeat()->set_at_observation_pose(!running);
        Send(hb);
        next_beat = Clock::now() + std::chrono::milliseconds(10);
      }
      while (auto m = link_->Pop()) {
        if (m->has_begin_episode()) {
          v1::ControllerMessage r;
          r.mutable_ready()->set_episode_id(m->begin_episode().episode_id());
          r.mutable_ready()->set_ok(true);
          r.mutable_ready()->set_at_observation_pose(true);
          Send(r);
        } else if (m->has_command()) {
          Update(m->command().command_id(), v1::COMMAND_STATE_ACCEPTED);
          running = m->command();
          done_at = Clock::now() + std::chrono::milliseconds(script_.execute_ms);
        } else if (m->has_cancel() && running && m->cancel().command_id() == running->command_id()) {
          if (script_.answer_cancel) {
            Update(running->command_id(), v1::COMMAND_STATE_CANCELED, "canceled: " + m->cancel().reason());
            running.reset();
          }
        } else if (m->has_estop()) {
          if (running) Update(running->command_id(), v1::COMMAND_STATE_CANCELED, "e-stop");
          running.reset();
        }
      }
      if (running && script_.finish && Clock::now() >= done_at) {
        const std::string skill = running->skill();
        if (script_.abort_skills.count(skill))
          Update(running->command_id(), v1::COMMAND_STATE_ABORTED, "precondition: " + skill);
        else
          Update(running->command_id(), v1::COMMAND_STATE_SUCCEEDED, "", skill == script_.complete_after_skill);
        running.reset();
      } else if (running) {
        v1::ControllerMessage m;
        m.mutable_update()->set_command_id(running->command_id());
        m.mutable_update()->set_state(v1::COMMAND_STATE_EXECUTING);
        m.mutable_update()->set_progress(0.5);
        Send(m);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }

  GatewayCore* core_;
  std::shared_ptr<FakeLink> link_;
  ControllerScript script_;
  std::string session_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> silent_{false};
  std::thread thread_;
};

GatewayOptions FastOptions() {
  GatewayOptions o;
  o.heartbeat_ms = 20;
  o.lost_after_heartbeats = 5;
  // Not 100 ms: on a loaded host the fake controller's thread can stall that long, and
  // a lost session would end the episode under test. Lost detection itself is tested
  // (ASilentControllerIsMarkedLost waits 3 s; gateway_rooms_test uses an injected clock).
  o.min_lost_after_ms = 1000;
  o.observation_timeout_ms = 2000;
  o.frame_wait_ms = 500;
  o.stored_frame_wait_ms = 50;
  o.cancel_grace_ms = 200;
  return o;
}

// Where the runner of `episode_id` is; kEnded for an unknown episode.
RunnerPhase PhaseOf(const GatewayCore& core, const std::string& episode_id) {
  auto p = core.EpisodePhase(episode_id);
  return p.ok() ? *p : RunnerPhase::kEnded;
}

const std::vector<std::string> kSkills = {"open(box)", "move(ball, box)", "close(box)"};

v1::RunEpisodeRequest Request(v1::EpisodeMode mode, int max_steps = 0) {
  v1::RunEpisodeRequest r;
  r.set_task("t");
  r.set_robot_id("r1");
  r.set_mode(mode);
  r.set_max_steps(max_steps);
  r.set_command_timeout_ms(2000);
  return r;
}

TEST(GatewayCore, SkillArguments) {
  EXPECT_EQ(SkillArguments("move(mango, fridge)"), (std::vector<std::string>{"mango", "fridge"}));
  EXPECT_EQ(SkillArguments("open(fridge)"), (std::vector<std::string>{"fridge"}));
  EXPECT_TRUE(SkillArguments("noop").empty());
}

TEST(GatewayCore, RegistrationIsValidatedAndASecondSessionIsRefused) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  auto link = std::make_shared<FakeLink>();
  v1::RegisterController reg;
  EXPECT_EQ(core.Register(reg, link).status().code(), absl::StatusCode::kInvalidArgument);
  reg.set_robot_id("r1");
  EXPECT_EQ(core.Register(reg, link).status().code(), absl::StatusCode::kInvalidArgument) << "no skills";
  reg.add_skills("open(box)");
  auto s1 = core.Register(reg, link);
  ASSERT_TRUE(s1.ok()) << s1.status();
  ASSERT_FALSE(link->All().empty());
  EXPECT_TRUE(link->All()[0].has_accepted());
  EXPECT_EQ(link->All()[0].accepted().session_id(), *s1);

  auto link2 = std::make_shared<FakeLink>();
  auto s2 = core.Register(reg, link2);
  EXPECT_EQ(s2.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(s2.status().message()), HasSubstr("already has a controller session"));
  EXPECT_TRUE(link2->All().empty()) << "the refused controller gets nothing";

  core.Disconnect(*s1, "test");
  EXPECT_TRUE(core.Register(reg, link2).ok()) << "free again after the first session ended";
}

TEST(GatewayCore, ASilentControllerIsMarkedLost) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  ASSERT_TRUE(WaitFor([&] { return core.ListRobots().size() == 1 && core.ListRobots()[0].connected(); }));
  ctl.Silence();
  ASSERT_TRUE(WaitFor([&] { return ctl.link()->closed(); }, 3000));
  EXPECT_EQ(ctl.link()->close_status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(ctl.link()->close_status().message()), HasSubstr("no message for"));
  EXPECT_FALSE(core.ListRobots()[0].connected());
  // A lost controller gets no command: an episode is refused.
  auto r = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(GatewayCore, AutonomousEpisodeSendsEveryCommandOnceInOrder) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.complete_after_skill = "close(box)";
  FakeController ctl(&core, "r1", kSkills, script);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->completed());
  EXPECT_EQ(report->end_reason(), "task complete");
  ASSERT_EQ(report->steps_size(), 3);
  const auto cmds = ctl.link()->Commands();
  ASSERT_EQ(cmds.size(), 3u);
  std::set<std::string> ids;
  for (size_t i = 0; i < cmds.size(); ++i) {
    EXPECT_EQ(cmds[i].sequence(), static_cast<int64_t>(i + 1)) << "strictly increasing per session";
    EXPECT_EQ(cmds[i].step(), static_cast<int>(i));
    EXPECT_EQ(cmds[i].skill(), peers.library.expert_sequence(static_cast<int>(i)));
    EXPECT_EQ(cmds[i].decision_id(), report->steps(static_cast<int>(i)).decision_id());
    EXPECT_EQ(cmds[i].command_id().size(), 36u) << "UUID";
    EXPECT_TRUE(cmds[i].has_deadline());
    ids.insert(cmds[i].command_id());
  }
  EXPECT_EQ(ids.size(), 3u) << "never sent twice";
  EXPECT_EQ(cmds[1].args_size(), 2);
  // GetResult is idempotent.
  for (const auto& s : report->steps()) {
    auto a = core.GetResult(s.command_id());
    auto b = core.GetResult(s.command_id());
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->state(), v1::COMMAND_STATE_SUCCEEDED);
    EXPECT_EQ(a->SerializeAsString(), b->SerializeAsString());
    EXPECT_EQ(a->decision_id(), s.decision_id());
  }
  EXPECT_EQ(core.GetResult("nope").status().code(), absl::StatusCode::kNotFound);
  // The store got the episode; the policy got episode, step and frame.
  ASSERT_EQ(peers.episodes.size(), 1u);
  EXPECT_EQ(peers.episodes[0].episode_id(), report->episode_id());
  EXPECT_EQ(peers.episodes[0].split(), "autonomous");
  ASSERT_EQ(peers.predictions.size(), 3u);
  EXPECT_EQ(peers.predictions[2].step(), 2);
  EXPECT_EQ(peers.predictions[2].episode_id(), report->episode_id());
  EXPECT_GT(peers.predictions[2].frame().frame_id(), 0);
  EXPECT_TRUE(peers.predictions[2].expected_skill().empty()) << "no expected skill outside evaluation";
  EXPECT_EQ(peers.dry_runs, 1) << "one warm-up per episode, before the first decision";
  EXPECT_TRUE(peers.predictions[0].dry_run() == false);
  // The final report went to the store, as returned.
  ASSERT_EQ(peers.stored_reports.size(), 1u);
  EXPECT_EQ(peers.stored_reports[0].SerializeAsString(), report->SerializeAsString());
  EXPECT_FALSE(peers.stored_reports[0].running());
  // Every command went to the store before it was sent (PENDING) and again when it ended,
  // linked to its decision.
  ASSERT_EQ(peers.stored_commands.size(), 6u);
  for (int i = 0; i < 3; ++i) {
    const v1::CommandResult& ahead = peers.stored_commands[2 * i];
    const v1::CommandResult& ended = peers.stored_commands[2 * i + 1];
    EXPECT_EQ(ahead.state(), v1::COMMAND_STATE_PENDING);
    EXPECT_EQ(ahead.command_id(), report->steps(i).command_id());
    EXPECT_EQ(ahead.skill(), report->steps(i).executed_skill());
    EXPECT_EQ(ended.command_id(), report->steps(i).command_id());
    EXPECT_EQ(ended.state(), v1::COMMAND_STATE_SUCCEEDED);
    EXPECT_EQ(ended.decision_id(), report->steps(i).decision_id());
  }
}

// Fail closed: a command the store cannot record is never sent.
TEST(GatewayCore, ACommandTheStoreCannotRecordIsNotSent) {
  FakePeers peers;
  peers.store_down = true;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS, 3), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("the store did not take the command's record"));
  EXPECT_THAT(report->end_reason(), HasSubstr("rejected"));
  EXPECT_TRUE(ctl.link()->Commands().empty()) << "nothing moves that is not recorded";
  EXPECT_TRUE(core.ListRobots()[0].command_id().empty()) << "the robot is free again";
}

TEST(GatewayCore, AbortedSkillEndsAnAutonomousEpisode) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.abort_skills = {"move(ball, box)"};
  FakeController ctl(&core, "r1", kSkills, script);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  ASSERT_TRUE(report.ok());
  ASSERT_EQ(report->steps_size(), 2);
  EXPECT_EQ(report->steps(1).command_state(), v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(report->end_reason(), HasSubstr("aborted: precondition"));
  EXPECT_EQ(ctl.link()->Commands().size(), 2u);
}

TEST(GatewayCore, SkillOutsideTheLibraryOrTheControllerIsNeverSent) {
  FakePeers peers;
  auto* extra = peers.library.add_skills();
  extra->set_name("shake(box)");
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);  // does not register shake(box)
  peers.predict_skill = [](int) { return std::string("fly(box)"); };
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  ASSERT_TRUE(report.ok());
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("not in the skill library"));

  peers.predict_skill = [](int) { return std::string("shake(box)"); };
  report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  ASSERT_TRUE(report.ok());
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("not among the skills the controller"));
  EXPECT_TRUE(ctl.link()->Commands().empty());
}

TEST(GatewayCore, StaleDecisionFrameIsNotSent) {
  FakePeers peers;
  peers.frame_age_ms = 5000;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  ASSERT_TRUE(report.ok());
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("ms old (limit 2000 ms)"));
  ASSERT_EQ(peers.stored_commands.size(), 1u) << "the refusal is stored with its reason";
  EXPECT_EQ(peers.stored_commands[0].state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(peers.stored_commands[0].reason(), HasSubstr("ms old (limit 2000 ms)"));
  EXPECT_EQ(peers.stored_commands[0].decision_id(), report->steps(0).decision_id());
  EXPECT_TRUE(ctl.link()->Commands().empty());
}

TEST(GatewayCore, TheDecisionWaitsBrieflyForTheStoredFrame) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  peers.unstored_polls = 5;  // ingest has not stored the frame for the first polls
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS, 1), nullptr);
  ASSERT_TRUE(report.ok());
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_GT(report->steps(0).frame_id(), 0);
  EXPECT_EQ(peers.predictions[0].frame().frame_id(), report->steps(0).frame_id());
  // A store that never catches up delays the decision by stored_frame_wait_ms at most.
  peers.unstored_polls = 1000000;
  const auto t0 = Clock::now();
  report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS, 1), nullptr);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->steps(0).frame_id(), 0);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_LT(Clock::now() - t0, std::chrono::milliseconds(400));
}

TEST(GatewayCore, EvaluationRecordsTheMistakeAndExecutesTheExpectedSkill) {
  FakePeers peers;
  peers.predict_skill = [](int step) { return std::string(step == 1 ? "close(box)" : (step == 0 ? "open(box)" : "close(box)")); };
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_EVALUATION), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 3);
  EXPECT_EQ(report->end_reason(), "expert sequence executed");
  EXPECT_TRUE(report->steps(0).correct());
  EXPECT_FALSE(report->steps(1).correct());
  EXPECT_EQ(report->steps(1).predicted_skill(), "close(box)");
  EXPECT_EQ(report->steps(1).executed_skill(), "move(ball, box)");
  EXPECT_EQ(report->correct_prefix(), 1);
  EXPECT_EQ(report->mistakes(), 1);
  EXPECT_DOUBLE_EQ(report->completion_rate(), 1.0 / 3.0);
  const auto cmds = ctl.link()->Commands();
  ASSERT_EQ(cmds.size(), 3u);
  EXPECT_EQ(cmds[1].skill(), "move(ball, box)");
  EXPECT_EQ(peers.predictions[1].expected_skill(), "move(ball, box)") << "recorded with the decision";
  ASSERT_EQ(peers.episodes.size(), 1u);
  EXPECT_EQ(peers.episodes[0].steps_size(), 3) << "the store episode lists the executed expert skills";
}

TEST(GatewayCore, SupervisedWaitsForApprovalAndStoresTheOverride) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto req = Request(v1::EPISODE_MODE_SUPERVISED, 2);
  req.set_episode_id("sup-1");
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(req, nullptr); });
  // Nothing moves before the operator's verdict.
  v1::ApproveRequest ap;
  ap.set_episode_id("sup-1");
  ap.set_decision_id("wrong");
  ASSERT_TRUE(WaitFor([&] { return peers.Predictions() == 1; }));
  EXPECT_EQ(core.Approve(ap).status().code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(WaitFor([&] { return PhaseOf(core, "sup-1") == RunnerPhase::kAwaitingVerdict; }))
      << "the runner blocks on the operator's verdict";
  EXPECT_TRUE(ctl.link()->Commands().empty());
  ap.set_decision_id("d-1");
  ap.set_operator_id("alice");
  absl::StatusOr<v1::ApproveResponse> a;
  ASSERT_TRUE(WaitFor([&] { return (a = core.Approve(ap)).ok(); })) << a.status();
  EXPECT_EQ(a->skill(), "open(box)");
  // Step 1: override.
  v1::OverrideRequest ov;
  ov.set_episode_id("sup-1");
  ov.set_skill("teleport(box)");
  ASSERT_TRUE(WaitFor([&] { return peers.Predictions() == 2; }));
  ASSERT_TRUE(WaitFor([&] { return core.Override(ov).status().code() == absl::StatusCode::kInvalidArgument; }))
      << "a skill outside the library is refused at once";
  ov.set_skill("close(box)");
  ov.set_reason("the ball is already inside");
  ov.set_operator_id("alice");
  absl::StatusOr<v1::OverrideResponse> o;
  ASSERT_TRUE(WaitFor([&] { return (o = core.Override(ov)).ok(); }));
  runner.join();
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 2);
  EXPECT_FALSE(report->steps(0).overridden());
  EXPECT_TRUE(report->steps(1).overridden());
  EXPECT_EQ(report->steps(1).predicted_skill(), "move(ball, box)");
  EXPECT_EQ(report->steps(1).executed_skill(), "close(box)");
  ASSERT_EQ(peers.overrides.size(), 1u);
  EXPECT_EQ(peers.overrides[0].decision_id(), "d-2");
  EXPECT_EQ(peers.overrides[0].skill(), "close(box)");
  EXPECT_EQ(peers.overrides[0].operator_id(), "alice");
  EXPECT_EQ(o->override_id(), "o-1");
  const auto cmds = ctl.link()->Commands();
  ASSERT_EQ(cmds.size(), 2u);
  EXPECT_EQ(cmds[1].skill(), "close(box)");
}

TEST(GatewayCore, EStopPreemptsAndLatchesUntilReset) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.finish = false;  // the first command runs until stopped
  FakeController ctl(&core, "r1", kSkills, script);
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr); });
  ASSERT_TRUE(WaitFor([&] { return ctl.link()->Commands().size() == 1; }));
  // Queue something behind the e-stop: it must still be delivered first.
  EXPECT_EQ(core.EStop("r1", "hand in the workspace"), 1);
  runner.join();
  ASSERT_TRUE(report.ok());
  EXPECT_THAT(report->end_reason(), HasSubstr("e-stop: hand in the workspace"));
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_CANCELED);
  auto res = core.GetResult(report->steps(0).command_id());
  ASSERT_TRUE(res.ok());
  EXPECT_EQ(res->state(), v1::COMMAND_STATE_CANCELED);
  bool saw_estop = false;
  for (const auto& m : ctl.link()->All()) saw_estop |= m.has_estop();
  EXPECT_TRUE(saw_estop);
  EXPECT_TRUE(core.ListRobots()[0].estopped());

  // Latched: nothing runs, nothing is sent.
  auto again = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(again.status().message()), HasSubstr("latched"));
  {
    const auto robots = core.ListRobots();
    ASSERT_EQ(robots.size(), 1u);
    EXPECT_TRUE(robots[0].estopped());
    EXPECT_TRUE(robots[0].episode_id().empty()) << "the refused episode never started";
    EXPECT_TRUE(robots[0].command_id().empty()) << "nothing in flight";
  }
  EXPECT_EQ(ctl.link()->Commands().size(), 1u);

  // A global e-stop cannot be reset per robot; its reset leaves r1's own latch.
  core.EStop("", "everything");
  EXPECT_EQ(core.ResetEStop("r1", "bob").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(core.ResetEStop("", "").code(), absl::StatusCode::kInvalidArgument) << "a reset names its operator";
  ASSERT_TRUE(core.ResetEStop("", "bob", "cell checked").ok());
  EXPECT_TRUE(core.ListRobots()[0].estopped()) << "latched for its own reason";
  ASSERT_TRUE(core.ResetEStop("r1", "bob", "hand out of the workspace").ok());
  EXPECT_FALSE(core.ListRobots()[0].estopped());
}

// The kill -9: the latch is in a file written before EStop returns, so a gateway that
// dies and starts again (a new GatewayCore on the same file) still refuses to move the robot
// and tells it to stop as soon as it reconnects. A reset that cannot be recorded is refused.
TEST(GatewayCore, TheEStopSurvivesAGatewayRestart) {
  char tmpl[] = "/tmp/ct_gateway_estop_XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  GatewayOptions options = FastOptions();
  const std::string dir = std::string(tmpl) + "/state";
  std::filesystem::create_directory(dir);
  options.estop_state_path = dir + "/estop.json";
  FakePeers peers;
  {
    GatewayCore before(options, peers.Make());
    before.EStop("r1", "hand in the workspace");
  }  // no clean shutdown is needed: the file was complete when EStop returned
  GatewayCore after(options, peers.Make());
  auto link = std::make_shared<FakeLink>();
  v1::RegisterController reg;
  reg.set_robot_id("r1");
  reg.add_skills("open(box)");
  ASSERT_TRUE(after.Register(reg, link).ok());
  bool told_to_stop = false;
  for (const auto& m : link->All()) told_to_stop |= m.has_estop();
  EXPECT_TRUE(told_to_stop);
  auto refused = after.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS), nullptr);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("hand in the workspace"));

  // The state directory is replaced by a plain file (ENOTDIR, also for root): the reset cannot
  // be recorded, so it does not happen.
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(util::WriteFile(dir, "not a directory").ok());
  const absl::Status s = after.ResetEStop("r1", "bob", "checked");
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("stays latched"));
  EXPECT_TRUE(after.ListRobots()[0].estopped());
  std::filesystem::remove(dir);
  std::filesystem::create_directory(dir);
  ASSERT_TRUE(after.ResetEStop("r1", "bob", "checked").ok());
  EXPECT_FALSE(after.ListRobots()[0].estopped());
  GatewayCore third(options, peers.Make());
  EXPECT_TRUE(third.ListRobots().empty() || !third.ListRobots()[0].estopped());
  std::filesystem::remove_all(tmpl);
}

TEST(GatewayCore, AnEStoppedRobotStaysStoppedWhenItReconnects) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  core.EStop("r9", "before it ever connected");
  auto link = std::make_shared<FakeLink>();
  v1::RegisterController reg;
  reg.set_robot_id("r9");
  reg.add_skills("open(box)");
  ASSERT_TRUE(core.Register(reg, link).ok());
  // Heartbeats (every 20 ms here) may interleave under load; what matters is the order of the
  // rest: the acceptance, then the latched e-stop, and nothing else.
  std::vector<v1::GatewayMessage> all;
  for (const auto& m : link->All())
    if (!m.has_heartbeat()) all.push_back(m);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_TRUE(all[0].has_accepted());
  EXPECT_TRUE(all[1].has_estop());
}

TEST(GatewayCore, DeadlineCancelsOnTheStream) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.finish = false;
  FakeController ctl(&core, "r1", kSkills, script);
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_command_timeout_ms(100);
  auto report = core.RunEpisode(req, nullptr);
  ASSERT_TRUE(report.ok());
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_CANCELED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("deadline of 100 ms exceeded"));
  bool saw_cancel = false;
  for (const auto& m : ctl.link()->All()) saw_cancel |= m.has_cancel();
  EXPECT_TRUE(saw_cancel);
}

TEST(GatewayCore, DeadlineWithoutAnswerIsRejectedAtTheGateway) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.finish = false;
  script.answer_cancel = false;
  FakeController ctl(&core, "r1", kSkills, script);
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_command_timeout_ms(100);
  auto report = core.RunEpisode(req, nullptr);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("did not confirm the cancel"));
}

TEST(GatewayCore, PauseStepResume) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  ControllerScript script;
  script.execute_ms = 150;
  FakeController ctl(&core, "r1", kSkills, script);
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS, 3);
  req.set_episode_id("p-1");
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(req, nullptr); });
  ASSERT_TRUE(WaitFor([&] { return ctl.link()->Commands().size() == 1; }));
  ASSERT_TRUE(core.Pause("p-1").ok());
  ASSERT_TRUE(WaitFor([&] { return PhaseOf(core, "p-1") == RunnerPhase::kPaused; }))
      << "the runner stops at the pause gate after the current command";
  EXPECT_EQ(ctl.link()->Commands().size(), 1u) << "paused after the current command";
  auto st = core.Step("p-1", nullptr);
  ASSERT_TRUE(st.ok()) << st.status();
  EXPECT_EQ(st->step(), 1);
  EXPECT_EQ(st->command_state(), v1::COMMAND_STATE_SUCCEEDED);
  ASSERT_TRUE(WaitFor([&] { return PhaseOf(core, "p-1") == RunnerPhase::kPaused; }));
  EXPECT_EQ(ctl.link()->Commands().size(), 2u) << "one step, then paused again";
  ASSERT_TRUE(core.Resume("p-1").ok());
  runner.join();
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->steps_size(), 3);
  EXPECT_EQ(core.Step("p-1", nullptr).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(core.Pause("nope").code(), absl::StatusCode::kNotFound);
}

TEST(GatewayCore, WatchReplaysAnEpisodeAndEnds) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto req = Request(v1::EPISODE_MODE_EVALUATION);
  req.set_episode_id("w-1");
  auto report = core.RunEpisode(req, nullptr);
  ASSERT_TRUE(report.ok());
  v1::WatchEpisodeRequest wr;
  wr.set_episode_id("w-1");
  std::vector<std::string> kinds;
  ASSERT_TRUE(core.Watch(wr, [&](const v1::EpisodeEvent& e) {
                    kinds.push_back(e.kind());
                    return true;
                  }, nullptr).ok());
  ASSERT_FALSE(kinds.empty());
  EXPECT_EQ(kinds.front(), "started");
  EXPECT_EQ(kinds.back(), "ended");
  EXPECT_EQ(std::count(kinds.begin(), kinds.end(), "decision"), 3);
  EXPECT_EQ(std::count(kinds.begin(), kinds.end(), "command"), 3);
  EXPECT_EQ(core.Watch([] { v1::WatchEpisodeRequest r; r.set_episode_id("x"); return r; }(),
                       [](const v1::EpisodeEvent&) { return true; }, nullptr)
                .code(),
            absl::StatusCode::kNotFound);
}

TEST(GatewayCore, RunEpisodeRefusesWhatItCannotRun) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  EXPECT_EQ(core.RunEpisode(req, nullptr).status().code(), absl::StatusCode::kFailedPrecondition) << "no controller";
  FakeController ctl(&core, "r1", {"open(box)"});
  req.set_task("other");
  EXPECT_EQ(core.RunEpisode(req, nullptr).status().code(), absl::StatusCode::kFailedPrecondition) << "no library";
  req.set_task("t");
  req.set_mode(v1::EPISODE_MODE_EVALUATION);
  auto r = core.RunEpisode(req, nullptr);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("did not register skill 'move(ball, box)'"));
  req.clear_task();
  EXPECT_EQ(core.RunEpisode(req, nullptr).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(GatewayCore, RequestLimitsAndIdsAreBounded) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  const auto refused = [&](const v1::RunEpisodeRequest& req) {
    auto r = core.RunEpisode(req, nullptr);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(r.status().message());
  };
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS, 1001);
  EXPECT_THAT(refused(req), HasSubstr("max_steps is 1001; at most 1000"));
  req = Request(v1::EPISODE_MODE_SUPERVISED);
  req.set_approval_timeout_ms(2000000000);
  EXPECT_THAT(refused(req), HasSubstr("approval_timeout_ms"));
  req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_max_frame_age_ms(600000);
  EXPECT_THAT(refused(req), HasSubstr("max_frame_age_ms is 600000; at most 60000"));
  req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_command_timeout_ms(3600000);
  EXPECT_THAT(refused(req), HasSubstr("command_timeout_ms"));
  req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_episode_id("ep\n{\"event\":\"estop_reset\"}");
  EXPECT_THAT(refused(req), HasSubstr("episode_id has character 10"));
  EXPECT_TRUE(ctl.link()->Commands().empty());
  EXPECT_TRUE(peers.predictions.empty());
}

// The operator's verdict does not make an old decision frame acceptable: its age is taken
// when the decision is made and checked before the approved skill is sent.
TEST(GatewayCore, SupervisedStaleDecisionFrameIsNotSentEvenWhenApproved) {
  FakePeers peers;
  peers.frame_age_ms = 5000;
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto req = Request(v1::EPISODE_MODE_SUPERVISED, 1);
  req.set_episode_id("sup-stale");
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(req, nullptr); });
  ASSERT_TRUE(WaitFor([&] { return PhaseOf(core, "sup-stale") == RunnerPhase::kAwaitingVerdict; }));
  v1::ApproveRequest ap;
  ap.set_episode_id("sup-stale");
  ap.set_decision_id("d-1");
  ap.set_operator_id("alice");
  absl::StatusOr<v1::ApproveResponse> a;
  ASSERT_TRUE(WaitFor([&] { return (a = core.Approve(ap)).ok(); })) << a.status();
  runner.join();
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("ms old (limit 2000 ms)"));
  EXPECT_GE(report->steps(0).frame_age_ms(), 5000);
  EXPECT_TRUE(ctl.link()->Commands().empty());
}

}  // namespace
}  // namespace concepttree::services
