// GatewayCore's safety rules without gRPC (fake peers and controller, gateway_core_fixture.h):
// the e-stop (preemption, latch, reconnect, a restart through its file), nothing sent on a
// stale decision frame or without the store's record of the command, and bounded requests.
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
#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "tests/gateway/gateway_core_fixture.h"
#include "tests/gateway/gateway_fakes.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;
using testing::FakePeers;
using testing::WaitFor;
using testing::Clock;

using gateway_test::ControllerScript;
using gateway_test::FakeController;
using gateway_test::FakeLink;
using gateway_test::FastOptions;
using gateway_test::kSkills;
using gateway_test::PhaseOf;
using gateway_test::Request;

// Fail closed: a command the store cannot record is never sent.
TEST(GatewayCore, ACommandTheStoreCannotRecordIsNotSent) {
  FakePeers peers;
  peers.store_down = true;
  GatewayOptions o = FastOptions();
  o.store_pause_ms = 300;
  GatewayCore core(o, peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS, 3), nullptr);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 1);
  EXPECT_EQ(report->steps(0).command_state(), v1::COMMAND_STATE_REJECTED);
  EXPECT_THAT(report->steps(0).reason(), HasSubstr("the store did not take the command's record"));
  EXPECT_THAT(report->end_reason(), HasSubstr("the store did not come back within 300 ms"))
      << "it paused for the store, then ended";
  EXPECT_TRUE(ctl.link()->Commands().empty()) << "nothing moves that is not recorded";
  EXPECT_TRUE(core.ListRobots()[0].command_id().empty()) << "the robot is free again";
}

// The store back within store_pause_ms: the paused episode runs the step again and goes on.
TEST(GatewayCore, AnEpisodePausedForTheStoreGoesOnWhenTheStoreIsBack) {
  FakePeers peers;
  peers.store_down = true;
  GatewayOptions o = FastOptions();
  o.store_pause_ms = 5000;
  GatewayCore core(o, peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(Request(v1::EPISODE_MODE_AUTONOMOUS, 3), nullptr); });
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // the first record refused, the episode paused
  EXPECT_TRUE(ctl.link()->Commands().empty()) << "nothing sent while the store refuses records";
  peers.store_down = false;
  runner.join();
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->steps_size(), 3) << report->end_reason();
  for (const auto& st : report->steps()) EXPECT_EQ(st.command_state(), v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_EQ(ctl.link()->Commands().size(), 3u) << "each step's command sent once, none for the refused one";
  bool refused_row = false;
  {
    std::lock_guard<std::mutex> lock(peers.mu);
    for (const auto& c : peers.stored_commands)
      refused_row |= c.state() == v1::COMMAND_STATE_REJECTED &&
                     absl::StrContains(c.reason(), "the store did not take the command's record");
  }
  EXPECT_TRUE(refused_row) << "the command that was not sent is stored once the store is back";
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
  std::vector<v1::ControllerSessionResponse> all;
  for (const auto& m : link->All())
    if (!m.has_heartbeat()) all.push_back(m);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_TRUE(all[0].has_accepted());
  EXPECT_TRUE(all[1].has_estop());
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


TEST(GatewayCore, TheRobotTableAndTheWatchersAreCapped) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());
  // E-stops for robots that never connected fill the table up to its cap; a stop past it is
  // still latched, it only gets no row.
  for (size_t i = 0; i < SessionTable::kMaxRobots; ++i) core.EStop("ghost-" + std::to_string(i), "test");
  core.EStop("one-too-many", "test");
  EXPECT_EQ(core.ListRobots().size(), SessionTable::kMaxRobots);
  v1::RegisterController reg;
  reg.set_robot_id("one-too-many");
  reg.add_skills("open(box)");
  auto link = std::make_shared<FakeLink>();
  const auto refused = core.Register(reg, link);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted) << refused.status();
  // A robot the table knows still registers (and gets its latched stop).
  reg.set_robot_id("ghost-7");
  ASSERT_TRUE(core.Register(reg, link).ok());

  // Watchers: kMaxWatchers open streams, then RESOURCE_EXHAUSTED until one closes.
  std::atomic<bool> release{false};
  std::atomic<int> open{0};
  std::vector<std::thread> watchers;
  for (int i = 0; i < GatewayState::kMaxWatchers; ++i)
    watchers.emplace_back([&] {
      ++open;
      const absl::Status s = core.Watch({}, [](const v1::EpisodeEvent&) { return true; }, [&] { return release.load(); });
      EXPECT_TRUE(s.ok()) << s;
    });
  EXPECT_TRUE(WaitFor([&] { return core.OpenWatchers() == GatewayState::kMaxWatchers; }));
  EXPECT_EQ(core.Watch({}, [](const v1::EpisodeEvent&) { return true; }, [] { return true; }).code(),
            absl::StatusCode::kResourceExhausted)
      << "the watcher past the cap was not refused";
  release = true;
  for (auto& t : watchers) t.join();
  EXPECT_EQ(open.load(), GatewayState::kMaxWatchers);
  EXPECT_TRUE(core.Watch({}, [](const v1::EpisodeEvent&) { return true; }, [] { return true; }).ok())
      << "a closed watcher frees its place";
}


v1::RobotInfo RobotIn(const GatewayCore& core, const std::string& id) {
  for (const auto& r : core.ListRobots())
    if (r.robot_id() == id) return r;
  return {};
}

TEST(GatewayCore, AStopIsAcknowledgedOrTheControllerLosesItsSession) {
  FakePeers peers;
  GatewayOptions o = FastOptions();
  o.estop_ack_timeout_ms = 300;
  GatewayCore core(o, peers.Make());
  FakeController heeds(&core, "r1", kSkills);
  ControllerScript deaf_script;
  deaf_script.acknowledge_estop = false;
  FakeController deaf(&core, "r2", kSkills, deaf_script);
  core.EStop("", "hand in the cell");
  // Each stop carries an id to acknowledge.
  std::string deaf_stop_id;
  for (const auto& m : deaf.link()->All())
    if (m.has_estop()) deaf_stop_id = m.estop().estop_id();
  ASSERT_FALSE(deaf_stop_id.empty());
  // An acknowledgement of some other stop counts for nothing.
  v1::ControllerSessionRequest wrong;
  wrong.mutable_estop_ack()->set_estop_id("not-" + deaf_stop_id);
  ASSERT_TRUE(core.OnMessage(deaf.session(), wrong).ok());
  EXPECT_FALSE(RobotIn(core, "r2").estop_acknowledged());

  ASSERT_TRUE(WaitFor([&] { return RobotIn(core, "r1").estop_acknowledged(); }));
  ASSERT_TRUE(WaitFor([&] { return !RobotIn(core, "r2").connected(); })) << "the deaf controller kept its session";
  EXPECT_TRUE(RobotIn(core, "r1").connected()) << "the controller that confirmed the stop keeps its session";
  EXPECT_TRUE(RobotIn(core, "r2").estopped());
  EXPECT_FALSE(RobotIn(core, "r2").estop_acknowledged());
}

TEST(GatewayCore, AControllerThatStopsReadingLosesItsSession) {
  FakePeers peers;
  GatewayCore core(FastOptions(), peers.Make());  // a heartbeat to each controller every 20 ms
  FakeController reader(&core, "r1", kSkills);
  FakeController deaf(&core, "r2", kSkills);
  deaf.link()->SetCapacity(16);
  deaf.StopReading();  // it still sends its own heartbeats, so it is never silent
  ASSERT_TRUE(WaitFor([&] { return !RobotIn(core, "r2").connected(); }))
      << "a controller whose stream takes no more messages kept its session";
  EXPECT_TRUE(deaf.link()->closed());
  EXPECT_THAT(std::string(deaf.link()->close_status().message()), ::testing::HasSubstr("takes no more messages"));
  EXPECT_TRUE(RobotIn(core, "r1").connected()) << "the controller that reads keeps its session";
}

}  // namespace
}  // namespace concepttree::services
