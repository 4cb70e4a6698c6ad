// GatewayCore without gRPC: fake peers (store, ingest, policy) and a fake controller on a
// fake link (gateway_core_fixture.h). Sessions, the command table's guarantees, episode modes, pause/step,
// deadlines and the event stream.
#include "services/gateway/gateway_core.h"

#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <set>
#include <thread>

#include "gmock/gmock.h"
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

// Uncertainty gating: in an autonomous episode only the decision below the bound waits for the
// operator; the confident ones run at once. Bounds outside their ranges are refused.
TEST(GatewayCore, TheUncertaintyGateSendsOnlyUncertainDecisionsToTheOperator) {
  FakePeers peers;
  peers.decorate = [](int step, v1::Decision* d) {
    v1::PathStep* s = d->mutable_path()->add_steps();
    s->set_value(step == 1 ? 0.62 : 0.97);
    s->set_threshold(0.5);
    d->set_min_margin(std::abs(s->value() - 0.5));
    d->set_path_confidence(std::max(s->value(), 1 - s->value()));
  };
  GatewayCore core(FastOptions(), peers.Make());
  FakeController ctl(&core, "r1", kSkills);
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS, 3);
  req.set_episode_id("gated-1");
  req.mutable_gate()->set_min_confidence(0.8);
  absl::StatusOr<v1::EpisodeReport> report;
  std::thread runner([&] { report = core.RunEpisode(req, nullptr); });
  ASSERT_TRUE(WaitFor([&] { return PhaseOf(core, "gated-1") == RunnerPhase::kAwaitingVerdict; }));
  EXPECT_EQ(ctl.link()->Commands().size(), 1u) << "step 0 (confidence 0.97) ran without waiting";
  EXPECT_EQ(peers.Predictions(), 2u);
  v1::ApproveRequest ap;
  ap.set_episode_id("gated-1");
  ap.set_decision_id("d-2");
  ap.set_operator_id("alice");
  absl::StatusOr<v1::ApproveResponse> a;
  ASSERT_TRUE(WaitFor([&] { return (a = core.Approve(ap)).ok(); })) << a.status();
  runner.join();
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->steps_size(), 3);
  EXPECT_FALSE(report->steps(0).gated());
  EXPECT_TRUE(report->steps(1).gated());
  EXPECT_FALSE(report->steps(2).gated());
  EXPECT_NEAR(report->steps(1).path_confidence(), 0.62, 1e-12);
  EXPECT_NEAR(report->steps(1).min_margin(), 0.12, 1e-12);
  EXPECT_EQ(ctl.link()->Commands().size(), 3u);

  auto refused = [&](v1::EpisodeMode mode, double margin, double confidence) {
    auto r = Request(mode, 1);
    r.mutable_gate()->set_min_margin(margin);
    r.mutable_gate()->set_min_confidence(confidence);
    return std::string(core.RunEpisode(r, nullptr).status().message());
  };
  EXPECT_THAT(refused(v1::EPISODE_MODE_AUTONOMOUS, 0, 0.3), HasSubstr("gate.min_confidence is 0.3"));
  EXPECT_THAT(refused(v1::EPISODE_MODE_AUTONOMOUS, -1, 0), HasSubstr("gate.min_margin is -1"));
  EXPECT_THAT(refused(v1::EPISODE_MODE_EVALUATION, 0.1, 0), HasSubstr("gate is for supervised and autonomous"));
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
  std::vector<v1::EpisodeEventKind> kinds;
  ASSERT_TRUE(core.Watch(wr, [&](const v1::EpisodeEvent& e) {
                    kinds.push_back(e.kind());
                    return true;
                  }, nullptr).ok());
  ASSERT_FALSE(kinds.empty());
  EXPECT_EQ(kinds.front(), v1::EPISODE_EVENT_STARTED);
  EXPECT_EQ(kinds.back(), v1::EPISODE_EVENT_ENDED);
  EXPECT_EQ(std::count(kinds.begin(), kinds.end(), v1::EPISODE_EVENT_DECISION), 3);
  EXPECT_EQ(std::count(kinds.begin(), kinds.end(), v1::EPISODE_EVENT_COMMAND), 3);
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

}  // namespace
}  // namespace concepttree::services
