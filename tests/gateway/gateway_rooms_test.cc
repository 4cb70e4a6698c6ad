// The gateway's rooms on their own: the e-stop latch rules, session lost detection with an
// injected clock, the command ledger's state transitions (an ended command never changes),
// the event log, and the façade's use of the injected clock.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>

#include <stdlib.h>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "common/util/csv.h"
#include "services/gateway/command_ledger.h"
#include "services/gateway/estop_latch.h"
#include "services/gateway/event_log.h"
#include "services/gateway/gateway_core.h"
#include "services/gateway/outbound_queue.h"
#include "services/gateway/session_table.h"
#include "tests/gateway/gateway_fakes.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;
using std::chrono::milliseconds;

class NullLink : public ControllerLink {
 public:
  bool Send(const v1::ControllerSessionResponse&, bool) override {
    std::lock_guard<std::mutex> lock(mu_);
    ++sent_;
    return !closed_;
  }
  void Close(const absl::Status& s) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!closed_) status_ = s;
    closed_ = true;
  }
  bool closed() {
    std::lock_guard<std::mutex> lock(mu_);
    return closed_;
  }
  absl::Status status() {
    std::lock_guard<std::mutex> lock(mu_);
    return status_;
  }

 private:
  std::mutex mu_;
  int sent_ = 0;
  bool closed_ = false;
  absl::Status status_;
};

v1::RegisterController Registration(const std::string& robot, int heartbeat_ms) {
  v1::RegisterController reg;
  reg.set_robot_id(robot);
  reg.add_skills("open(box)");
  reg.set_heartbeat_ms(heartbeat_ms);
  return reg;
}

TEST(EStopLatch, PerRobotAndGlobalRules) {
  EStopLatch latch;
  EXPECT_FALSE(latch.Latched("r1"));
  latch.Latch("r1", "hand in the workspace");
  EXPECT_TRUE(latch.Latched("r1"));
  EXPECT_FALSE(latch.Latched("r2"));
  EXPECT_EQ(latch.Reason("r1"), "hand in the workspace");
  EXPECT_EQ(latch.StopMessage("r1"), "e-stop latched at the gateway: hand in the workspace");

  latch.Latch("", "everything");
  EXPECT_TRUE(latch.Latched("r2")) << "a global latch covers every robot, also unknown ones";
  EXPECT_EQ(latch.Reason("r2"), "everything");
  EXPECT_EQ(latch.Reason("r1"), "hand in the workspace") << "a robot's own reason wins";
  // A global e-stop cannot be reset per robot.
  const absl::Status refused = latch.CheckReset("r1");
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(refused.message()), HasSubstr("reset it with an empty robot_id"));
  latch.Reset("r1");  // ignored while the global latch holds
  EXPECT_TRUE(latch.Latched("r1"));
  EXPECT_TRUE(latch.CheckReset("").ok());
  latch.Reset("", "bob", "workspace clear");
  EXPECT_FALSE(latch.global());
  EXPECT_FALSE(latch.Latched("r2")) << "a global reset clears the global latch";
  EXPECT_TRUE(latch.Latched("r1")) << "... but not a robot latched for its own reason";
  EXPECT_EQ(latch.Reason("r1"), "hand in the workspace");
  latch.Reset("r1", "bob", "hand gone");
  EXPECT_FALSE(latch.Latched("r1"));

  latch.Latch("r1", "again");
  latch.Latch("r2", "too");
  ASSERT_TRUE(latch.CheckReset("r1").ok());
  latch.Reset("r1");
  EXPECT_FALSE(latch.Latched("r1"));
  EXPECT_TRUE(latch.Latched("r2")) << "a per-robot reset leaves the others latched";
}

TEST(EStopLatch, SurvivesARestartThroughItsFileAndFailsClosed) {
  char tmpl[] = "/tmp/ct_estop_XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string path = std::string(tmpl) + "/estop.json";
  std::string warning;
  EXPECT_FALSE(EStopLatch::LoadOrLatchAll(path, &warning).Latched("r1")) << "no file: nothing latched";
  EXPECT_TRUE(warning.empty());

  EStopLatch latch;
  latch.Latch("r1", "hand in the workspace", 1000);
  latch.Latch("", "everything", 2000);
  latch.Reset("", "alice", "cell checked", 3000);
  ASSERT_TRUE(util::WriteFileDurably(path, latch.ToJson()).ok());
  const EStopLatch back = EStopLatch::LoadOrLatchAll(path, &warning);
  EXPECT_TRUE(warning.empty()) << warning;
  EXPECT_TRUE(back.Latched("r1"));
  EXPECT_EQ(back.Reason("r1"), "hand in the workspace");
  EXPECT_FALSE(back.global());
  ASSERT_EQ(back.history().size(), 3u);
  EXPECT_EQ(back.history()[2].action, "reset");
  EXPECT_EQ(back.history()[2].operator_id, "alice");
  EXPECT_EQ(back.history()[2].reason, "cell checked");
  EXPECT_EQ(back.history()[2].unix_ms, 3000);

  // A damaged file stops everything, and says why.
  ASSERT_TRUE(util::WriteFile(path, "{\"format\": \"concepttree.estop.v1\", \"glo").ok());
  const EStopLatch damaged = EStopLatch::LoadOrLatchAll(path, &warning);
  EXPECT_TRUE(damaged.global());
  EXPECT_TRUE(damaged.Latched("any-robot"));
  EXPECT_THAT(warning, HasSubstr("unreadable"));
  EXPECT_THAT(damaged.Reason("any-robot"), HasSubstr("until an operator resets"));
  EXPECT_EQ(EStopLatch::FromJson("[1, 2]").status().code(), absl::StatusCode::kInvalidArgument);
  std::filesystem::remove_all(tmpl);
}

TEST(SessionTable, LostDetectionFollowsTheGivenClock) {
  SessionTable table(/*lost_after_heartbeats=*/3, /*min_lost_after_ms=*/500);
  const auto t0 = GatewayClock::time_point{} + std::chrono::hours(1);
  auto r = table.Open(Registration("r1", 100), std::make_shared<NullLink>(), t0);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(table.LostAfterMs(**r), 500) << "never before min_lost_after_ms";
  EXPECT_EQ(table.FindSession((*r)->session_id), *r);
  EXPECT_TRUE(table.Silent(t0 + milliseconds(500)).empty());
  ASSERT_EQ(table.Silent(t0 + milliseconds(501)).size(), 1u);
  (*r)->last_seen = t0 + milliseconds(400);  // a message
  EXPECT_TRUE(table.Silent(t0 + milliseconds(501)).empty());

  auto again = table.Open(Registration("r1", 100), std::make_shared<NullLink>(), t0);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(again.status().message()), HasSubstr("after 500 ms"));

  const std::string old_session = (*r)->session_id;
  (*r)->next_sequence = 7;
  EXPECT_NE(table.End(*r, "silent"), nullptr) << "the link goes to the caller to close";
  EXPECT_EQ(table.FindSession(old_session), nullptr);
  EXPECT_EQ((*r)->lost_reason, "silent");
  EXPECT_TRUE(table.Silent(t0 + std::chrono::hours(1)).empty()) << "only connected robots are lost";
  auto reopened = table.Open(Registration("r1", 2000), std::make_shared<NullLink>(), t0);
  ASSERT_TRUE(reopened.ok());
  EXPECT_NE((*reopened)->session_id, old_session);
  EXPECT_EQ((*reopened)->next_sequence, 1) << "sequence numbers are per session";
  EXPECT_EQ(table.LostAfterMs(**reopened), 6000);
  EXPECT_EQ(table.ConnectedIds(), std::vector<std::string>{"r1"});

  EXPECT_EQ(SessionTable::Validate(Registration("", 100)).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SessionTable::Validate(Registration("r2", 20000)).code(), absl::StatusCode::kInvalidArgument);
}

v1::CommandUpdate UpdateOf(const CommandRecord& c, v1::CommandState state, double progress = 0) {
  v1::CommandUpdate u;
  u.set_command_id(c.result.command_id());
  u.set_state(state);
  u.set_progress(progress);
  return u;
}

TEST(CommandLedger, StatesMoveForwardAndAnEndedCommandNeverChanges) {
  CommandLedger ledger(100);
  auto c = ledger.Insert(CommandLedger::Draft("r1", "open(box)", "d-1", "e-1", 0));
  EXPECT_EQ(c->result.command_id().size(), 36u) << "UUID";
  c->result.set_state(v1::COMMAND_STATE_SENT);
  EXPECT_EQ(*CommandLedger::Apply(c.get(), UpdateOf(*c, v1::COMMAND_STATE_ACCEPTED)), CommandLedger::Update::kProgress);
  EXPECT_EQ(c->result.state(), v1::COMMAND_STATE_ACCEPTED);
  EXPECT_EQ(*CommandLedger::Apply(c.get(), UpdateOf(*c, v1::COMMAND_STATE_EXECUTING, 7.0)),
            CommandLedger::Update::kProgress);
  EXPECT_DOUBLE_EQ(c->result.progress(), 1.0) << "clamped";
  EXPECT_EQ(*CommandLedger::Apply(c.get(), UpdateOf(*c, v1::COMMAND_STATE_ACCEPTED)), CommandLedger::Update::kProgress);
  EXPECT_EQ(c->result.state(), v1::COMMAND_STATE_EXECUTING) << "ACCEPTED does not go back";
  EXPECT_FALSE(CommandLedger::Apply(c.get(), UpdateOf(*c, v1::COMMAND_STATE_REJECTED)).ok())
      << "a controller may not report REJECTED";

  v1::CommandUpdate done = UpdateOf(*c, v1::COMMAND_STATE_SUCCEEDED);
  done.set_task_complete(true);
  EXPECT_EQ(*CommandLedger::Apply(c.get(), done), CommandLedger::Update::kFinal);
  EXPECT_TRUE(CommandLedger::Finalize(c.get(), v1::COMMAND_STATE_SUCCEEDED, ""));
  const std::string ended = c->result.SerializeAsString();
  EXPECT_TRUE(c->result.task_complete());
  EXPECT_TRUE(c->result.has_ended());

  EXPECT_FALSE(CommandLedger::Finalize(c.get(), v1::COMMAND_STATE_CANCELED, "e-stop"));
  for (auto st : {v1::COMMAND_STATE_ACCEPTED, v1::COMMAND_STATE_EXECUTING, v1::COMMAND_STATE_ABORTED,
                  v1::COMMAND_STATE_CANCELED, v1::COMMAND_STATE_REJECTED})
    EXPECT_EQ(*CommandLedger::Apply(c.get(), UpdateOf(*c, st)), CommandLedger::Update::kIgnored);
  EXPECT_EQ(c->result.SerializeAsString(), ended);
  auto got = ledger.Get(c->result.command_id());
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->SerializeAsString(), ended);
  EXPECT_EQ(ledger.Get("nope").status().code(), absl::StatusCode::kNotFound);
}

TEST(CommandLedger, EvictsOldResultsButNeverOneInFlight) {
  CommandLedger ledger(2);
  auto in_flight = ledger.Insert(CommandLedger::Draft("r1", "open(box)", "", "", 0));
  in_flight->result.set_state(v1::COMMAND_STATE_SENT);
  for (int i = 0; i < 3; ++i) {
    auto c = CommandLedger::Draft("r2", "open(box)", "", "", i);
    CommandLedger::Finalize(c.get(), v1::COMMAND_STATE_SUCCEEDED, "");
    ledger.Insert(c);
  }
  EXPECT_NE(ledger.Find(in_flight->result.command_id()), nullptr);
  CommandLedger::Finalize(in_flight.get(), v1::COMMAND_STATE_SUCCEEDED, "");
  ledger.Insert(CommandLedger::Draft("r3", "open(box)", "", "", 0));
  EXPECT_EQ(ledger.Find(in_flight->result.command_id()), nullptr) << "evicted once final";
  EXPECT_LE(ledger.size(), 3u);
}

TEST(EventLog, NumbersFiltersAndForgetsTheOldest) {
  EventLog log(3);
  for (int i = 0; i < 4; ++i) log.Emit(EventLog::Make(i % 2 ? "b" : "a", "r1", v1::EPISODE_EVENT_DECISION, i, ""));
  EXPECT_EQ(log.last_sequence(), 4);
  int64_t cursor = 0;
  const auto all = log.After(&cursor, "");
  ASSERT_EQ(all.size(), 3u) << "the first event was dropped";
  EXPECT_EQ(all[0].event_sequence(), 2);
  EXPECT_EQ(cursor, 4);
  cursor = 2;
  const auto b = log.After(&cursor, "b");
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].event_sequence(), 4);
  EXPECT_TRUE(log.After(&cursor, "").empty());
}

// The core's lost detection reads GatewayOptions::clock: a controller silent on the test
// clock is lost although hardly any real time passed.
TEST(GatewayCoreClock, LostDetectionUsesTheInjectedClock) {
  std::atomic<int64_t> offset_ms{0};
  GatewayOptions o;
  o.heartbeat_ms = 20;
  o.lost_after_heartbeats = 3;
  o.min_lost_after_ms = 60000;  // a minute on the test clock
  o.clock = [&] { return GatewayClock::now() + milliseconds(offset_ms.load()); };
  testing::FakePeers peers;
  GatewayCore core(o, peers.Make());
  auto link = std::make_shared<NullLink>();
  ASSERT_TRUE(core.Register(Registration("r1", 20), link).ok());
  ASSERT_EQ(core.ListRobots().size(), 1u);
  EXPECT_TRUE(core.ListRobots()[0].connected());
  EXPECT_FALSE(link->closed());
  offset_ms = 61000;
  ASSERT_TRUE(testing::WaitFor([&] { return link->closed(); }, 5000));
  EXPECT_EQ(link->status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(link->status().message()), HasSubstr("lost after 60000 ms"));
  EXPECT_FALSE(core.ListRobots()[0].connected());
}

TEST(OutboundQueue, FullRefusesMoreButTheStopIsNeverRefusedAndGoesFirst) {
  OutboundQueue q(3);
  auto beat = [](int64_t s) {
    v1::ControllerSessionResponse m;
    m.mutable_heartbeat()->mutable_time()->set_seconds(s);
    return m;
  };
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(q.Push(beat(i), false));
  EXPECT_FALSE(q.refused());
  EXPECT_FALSE(q.Push(beat(3), false)) << "a fourth message waits for a controller that is not reading";
  EXPECT_TRUE(q.refused());
  EXPECT_EQ(q.size(), 3u) << "nothing queued by the refused push";
  v1::ControllerSessionResponse stop;
  stop.mutable_estop()->set_estop_id("s-1");
  EXPECT_TRUE(q.Push(stop, true)) << "the stop is never refused";
  auto first = q.Pop();
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->estop().estop_id(), "s-1") << "the stop is written before everything queued";
  for (int i = 0; i < 3; ++i) {
    auto m = q.Pop();
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(m->heartbeat().time().seconds(), i) << "the rest keep their order";
  }
  EXPECT_FALSE(q.Pop().has_value());
  EXPECT_TRUE(q.Push(beat(4), false)) << "room again once the controller reads";
}

}  // namespace
}  // namespace concepttree::services
