// Store tests: commands and episode reports (common/store/commands.cc).
#include "common/store/store.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::HasSubstr;
using testing::StoreTest;

TEST_P(StoreTest, TheRecordsOfWhatTheArmDidAreCommittedAtFullTheRestAtTheDatabaseLevel) {
  AddModel("m1");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-live")));
  const int64_t start = store_->FullSyncCommits();
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  EXPECT_EQ(store_->FullSyncCommits(), start) << "an episode row is at the database's level (NORMAL)";
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  EXPECT_EQ(store_->FullSyncCommits(), start + 1) << "a decision commits at FULL";
  v1::CommandResult c;
  c.set_command_id("c-1");
  c.set_decision_id("d-1");
  c.set_episode_id("ep-live");
  c.set_robot_id("panda-1");
  c.set_sequence(1);
  c.set_skill("open(fridge)");
  c.set_state(v1::COMMAND_STATE_PENDING);
  ASSERT_OK(store_->PutCommand(c));
  EXPECT_EQ(store_->FullSyncCommits(), start + 2) << "a command commits at FULL";
  v1::Override ov;
  ov.set_decision_id("d-1");
  ov.set_skill("close(fridge)");
  ov.set_reason("door already open");
  ov.set_operator_id("bob");
  ASSERT_OK(store_->PutOverride(ov));
  EXPECT_EQ(store_->FullSyncCommits(), start + 3) << "an override commits at FULL";
}

TEST_P(StoreTest, CommandsAreStoredWithTheirDecisionAndNeverChangeOnceEnded) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  v1::CommandResult c;
  c.set_command_id("c-1");
  c.set_decision_id("d-1");
  c.set_episode_id("ep-live");
  c.set_robot_id("panda-1");
  c.set_step(0);
  c.set_sequence(1);
  c.set_skill("open(fridge)");
  c.set_state(v1::COMMAND_STATE_EXECUTING);
  c.set_progress(0.4);
  c.mutable_sent()->set_seconds(1700000501);
  ASSERT_OK(store_->PutCommand(c));
  c.set_state(v1::COMMAND_STATE_SUCCEEDED);
  c.set_progress(1.0);
  c.set_at_observation_pose(true);
  c.mutable_ended()->set_seconds(1700000509);
  ASSERT_OK(store_->PutCommand(c));
  ASSERT_OK(store_->PutCommand(c));  // the same final state again: a no-op

  // A record-mode command has no decision; a rejected one keeps its reason.
  v1::CommandResult rec = c;
  rec.set_command_id("c-2");
  rec.clear_decision_id();
  rec.set_step(1);
  rec.set_sequence(2);
  rec.set_skill("close(fridge)");
  rec.set_state(v1::COMMAND_STATE_REJECTED);
  rec.set_reason("decision frame is 3000 ms old (limit 2000 ms); not sent");
  ASSERT_OK(store_->PutCommand(rec));

  auto by_episode = store_->ListCommands("ep-live", "");
  ASSERT_OK(by_episode);
  ASSERT_EQ(by_episode->size(), 2u);
  EXPECT_TRUE(MessageDifferencer::Equals((*by_episode)[0], c)) << (*by_episode)[0].DebugString();
  EXPECT_TRUE(MessageDifferencer::Equals((*by_episode)[1], rec)) << (*by_episode)[1].DebugString();
  auto by_decision = store_->ListCommands("", "d-1");
  ASSERT_OK(by_decision);
  ASSERT_EQ(by_decision->size(), 1u);
  EXPECT_EQ((*by_decision)[0].command_id(), "c-1");

  // Ended commands never change; the row is untouched by the refused write.
  v1::CommandResult late = c;
  late.set_state(v1::COMMAND_STATE_CANCELED);
  auto refused = store_->PutCommand(late);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("already ended as COMMAND_STATE_SUCCEEDED"));
  late = c;
  late.set_skill("close(fridge)");
  late.set_state(v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_THAT(store_->PutCommand(late).status().message(), HasSubstr("skill and decision never change"));
  EXPECT_EQ((*store_->ListCommands("ep-live", ""))[0].state(), v1::COMMAND_STATE_SUCCEEDED);

  // Bad input names the problem.
  v1::CommandResult bad = c;
  bad.set_command_id("c-3");
  bad.set_decision_id("d-404");
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("command.decision_id: decision 'd-404' does not exist"));
  bad.clear_decision_id();
  bad.clear_skill();
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("command.skill is empty"));
  bad.set_skill("x");
  bad.set_state(v1::COMMAND_STATE_UNSPECIFIED);
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("state is not set"));
  bad.set_state(v1::COMMAND_STATE_SENT);
  bad.set_progress(1.5);
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("outside [0, 1]"));
  EXPECT_EQ(store_->ListCommands("", "").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ListCommands("ep-live", "d-1").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(store_->ListCommands("ep-none", "")->empty());
}

TEST_P(StoreTest, EpisodeReportsRoundTripAndOnlyFinalOnesAreStored) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-r")));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r").status().code(), absl::StatusCode::kNotFound);
  v1::EpisodeReport r;
  r.set_episode_id("ep-r");
  r.set_task("heat-bread");
  r.set_mode(v1::EPISODE_MODE_EVALUATION);
  r.set_robot_id("panda-1");
  r.set_running(true);
  auto* st = r.add_steps();
  st->set_step(0);
  st->set_predicted_skill("open(microwave)");
  st->set_expected_skill("open(microwave)");
  st->set_executed_skill("open(microwave)");
  st->set_command_state(v1::COMMAND_STATE_SUCCEEDED);
  auto running = store_->PutEpisodeReport(r);
  EXPECT_EQ(running.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(running.status().message(), HasSubstr("still running"));
  r.set_running(false);
  r.set_completed(false);
  r.set_completion_rate(1.0 / 7);
  r.set_end_reason("step limit (1) reached");
  ASSERT_OK(store_->PutEpisodeReport(r));
  auto back = store_->GetEpisodeReport("ep-r");
  ASSERT_OK(back);
  EXPECT_TRUE(MessageDifferencer::Equals(*back, r));
  r.set_end_reason("replaced");
  ASSERT_OK(store_->PutEpisodeReport(r));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r")->end_reason(), "replaced");

  v1::EpisodeReport orphan = r;
  orphan.set_episode_id("ep-404");
  EXPECT_THAT(store_->PutEpisodeReport(orphan).status().message(), HasSubstr("episode 'ep-404' does not exist"));
  r.set_completion_rate(1.5);
  EXPECT_THAT(store_->PutEpisodeReport(r).status().message(), HasSubstr("outside [0, 1]"));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r")->end_reason(), "replaced") << "a refused write changes nothing";
}

}  // namespace
}  // namespace concepttree::store
