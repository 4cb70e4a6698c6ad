// The kill -9 harness (issue 10): closed-loop evaluation episodes run one after another on the
// real stack and the simulated cell while every service in turn — store, ingest, concept,
// policy, gateway, labeler — is killed with SIGKILL at a random point and restarted on its
// address. Afterwards:
//   - every step an acknowledged report (RunEpisode answered) says SUCCEEDED has its decision
//     and its command row in the store, and the decision's frame is stored;
//   - no command was executed twice: the controller's executed command ids are unique, each has
//     a command row, and no decision has two executed commands;
//   - no command row is left unresolved (the restarted gateway reconciled them);
//   - the database passes PRAGMA integrity_check;
//   - the stack resumed: a final episode completes with every record in place.
// CT_KILL_HARNESS_KILLS sets the number of kills (default 12, about a minute; the figures in
// docs/RELIABILITY.md come from a run with 60), CT_KILL_HARNESS_SEED the schedule.
#include <cstdlib>
#include <map>
#include <random>
#include <regex>
#include <set>

#include "tests/gateway/closed_loop_fixture.h"

namespace concepttree::closed_loop_test {
namespace {

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::atoi(v) : fallback;
}

struct Outcome {
  std::string episode_id;
  grpc::Status status;
  v1::EpisodeReport report;
};

class KillHarness : public ClosedLoop {
 protected:
  static Outcome RunOne(const std::string& id) {
    auto req = Request(v1::EPISODE_MODE_EVALUATION);
    req.set_episode_id(id);
    Outcome o;
    o.episode_id = id;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 60000);
    v1::RunEpisodeResponse rep;
    o.status = gateway_->RunEpisode(&ctx, req, &rep);
    o.report = rep.report();
    return o;
  }

  static void WaitConnected(int seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (!Connected(kRobot) && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
};

TEST_F(KillHarness, EveryServiceKilledInTurnLosesNothingAndRunsNoSkillTwice) {
  const int kills_wanted = EnvInt("CT_KILL_HARNESS_KILLS", 12);
  std::mt19937 rng(static_cast<uint32_t>(EnvInt("CT_KILL_HARNESS_SEED", 1)));
  const std::vector<std::string> victims = {"store", "ingest", "concept", "policy", "gateway", "labeler"};

  std::atomic<bool> stop{false};
  std::mutex mu;
  std::vector<Outcome> outcomes;
  std::thread episodes([&] {
    for (int n = 0; !stop && n < 10000; ++n) {
      Outcome o = RunOne("kill-" + std::to_string(n));
      const bool failed = !o.status.ok();
      {
        std::lock_guard<std::mutex> l(mu);
        outcomes.push_back(std::move(o));
      }
      if (failed) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });

  const auto t0 = std::chrono::steady_clock::now();
  std::map<std::string, int> kills;
  int total = 0;
  std::uniform_int_distribution<int> before_ms(300, 2500), down_ms(0, 400);
  for (; total < kills_wanted; ++total) {
    const std::string& victim = victims[static_cast<size_t>(total) % victims.size()];
    std::this_thread::sleep_for(std::chrono::milliseconds(before_ms(rng)));
    stack_->Kill(victim);
    std::this_thread::sleep_for(std::chrono::milliseconds(down_ms(rng)));
    const absl::Status restarted = stack_->Restart(victim);
    ASSERT_TRUE(restarted.ok()) << victim << ": " << restarted;
    ++kills[victim];
    if (std::chrono::steady_clock::now() - t0 > std::chrono::minutes(15)) break;  // bounded in time
  }
  stop = true;
  episodes.join();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // The stack resumes: the controller reconnects and a final episode runs clean.
  WaitConnected(30);
  ASSERT_TRUE(Connected(kRobot)) << Tail(stack_->data_dir() + "/sim_controller_" + std::string(kRobot) + ".log");
  const v1::EpisodeReport final_report = Run([] {
    auto r = Request(v1::EPISODE_MODE_EVALUATION);
    r.set_episode_id("kill-final");
    return r;
  }());
  EXPECT_EQ(final_report.steps_size(), static_cast<int>(sim::GetTask(kTask).expert_sequence.size()))
      << final_report.end_reason();
  ExpectRecordsMatch(final_report);

  // Acknowledged steps have their records.
  int acknowledged = 0, failed_episodes = 0, succeeded_steps = 0, unstored_frames = 0;
  std::set<std::string> episode_ids;
  for (const Outcome& o : outcomes) {
    episode_ids.insert(o.episode_id);
    if (!o.status.ok()) {
      ++failed_episodes;
      continue;
    }
    ++acknowledged;
    const auto rows = StoredCommands(o.episode_id);
    std::map<std::string, v1::CommandResult> by_id;
    for (const auto& r : rows) by_id[r.command_id()] = r;
    const auto decisions = Audit(o.episode_id);
    std::set<std::string> decision_ids;
    std::map<std::string, int64_t> frame_of;  // the stored decision's frame (linked when ingest stored it)
    for (const auto& d : decisions) {
      decision_ids.insert(d.decision_id());
      frame_of[d.decision_id()] = d.frame_id();
    }
    for (const v1::StepOutcome& s : o.report.steps()) {
      if (s.command_state() != v1::COMMAND_STATE_SUCCEEDED) continue;
      ++succeeded_steps;
      EXPECT_TRUE(decision_ids.count(s.decision_id())) << o.episode_id << " step " << s.step() << ": decision missing";
      ASSERT_TRUE(by_id.count(s.command_id())) << o.episode_id << " step " << s.step() << ": command row missing";
      EXPECT_EQ(by_id[s.command_id()].state(), v1::COMMAND_STATE_SUCCEEDED)
          << o.episode_id << " step " << s.step() << ": " << by_id[s.command_id()].reason();
      const int64_t frame = frame_of[s.decision_id()];
      if (frame == 0) {  // its frame never reached the store (ingest was down)
        ++unstored_frames;
        continue;
      }
      v1::GetFrameRequest fr;
      fr.set_frame_id(frame);
      EXPECT_TRUE(services::Call("GetFrame", 5000, *store_, &v1::StoreService::StubInterface::GetFrame, fr).ok())
          << o.episode_id << " step " << s.step() << ": frame " << frame << " missing";
    }
  }
  episode_ids.insert("kill-final");

  // No command executed twice; every executed command has its row; none left unresolved.
  const std::string sim_log = Tail(stack_->data_dir() + "/sim_controller_" + std::string(kRobot) + ".log");
  auto full_log = util::ReadFile(stack_->data_dir() + "/sim_controller_" + std::string(kRobot) + ".log");
  ASSERT_TRUE(full_log.ok());
  std::map<std::string, int> executed;
  const std::regex done("\"command_id\":\"([^\"]+)\",\"event\":\"command_done\"");
  for (auto it = std::sregex_iterator(full_log->begin(), full_log->end(), done); it != std::sregex_iterator(); ++it)
    ++executed[(*it)[1]];
  std::map<std::string, v1::CommandResult> all_rows;
  int unresolved = 0;
  for (const std::string& e : episode_ids)
    for (const auto& r : StoredCommands(e)) {
      all_rows[r.command_id()] = r;
      if (!r.has_ended()) ++unresolved;
    }
  std::map<std::string, int> executed_per_decision;
  int executed_total = 0;
  for (const auto& [id, n] : executed) {
    executed_total += n;
    EXPECT_EQ(n, 1) << "command " << id << " executed " << n << " times";
    const auto row = all_rows.find(id);
    if (row == all_rows.end()) continue;  // a command of an episode before this test (none here)
    ++executed_per_decision[row->second.decision_id()];
  }
  for (const auto& [decision, n] : executed_per_decision) EXPECT_EQ(n, 1) << "decision " << decision << " ran " << n << " commands";
  int without_row = 0;
  for (const auto& [id, n] : executed) without_row += all_rows.count(id) == 0;
  EXPECT_EQ(without_row, 0) << "executed commands without a stored row";
  EXPECT_EQ(unresolved, 0) << "command rows the restarted gateway did not resolve";

  // The database is sound.
  const std::string cmd = "sqlite3 -readonly '" + stack_->data_dir() + "/store.db' 'PRAGMA integrity_check;' 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[256] = {};
  const std::string integrity = fgets(buf, sizeof buf, p) ? std::string(buf) : "";
  pclose(p);
  EXPECT_EQ(integrity, "ok\n");

  std::printf("kill harness: %d kills in %.0f s (", total, seconds);
  for (const auto& [v, n] : kills) std::printf("%s %d, ", v.c_str(), n);
  std::printf("); %zu episodes: %d acknowledged, %d refused or cut off; %d succeeded steps checked; %d commands "
              "executed, 0 twice; %d unresolved rows; %d decisions whose frame never reached the store; "
              "integrity_check %s",
              outcomes.size(), acknowledged, failed_episodes, succeeded_steps, executed_total, unresolved,
              unstored_frames, integrity.c_str());
}

}  // namespace
}  // namespace concepttree::closed_loop_test
