// The rooms of the gateway and the one mutex that guards them all, shared by the façade
// (GatewayCore) and the episode runner: sessions, the command ledger, the e-stop latch,
// the event log and the running episodes. The *Locked methods cross rooms (a final command
// clears its robot's slot and emits an event) and need `mu` held. Peers and
// ControllerLink::Close are called without it; ControllerLink::Send with it.
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "services/gateway/command_ledger.h"
#include "services/gateway/estop_latch.h"
#include "services/gateway/event_log.h"
#include "services/gateway/gateway_options.h"
#include "services/gateway/session_table.h"

namespace concepttree::services {

// Where an episode's runner is; what tests and operators can wait for.
enum class RunnerPhase {
  kRunning,           // preparing a step, deciding, or executing a command
  kPaused,            // blocked between steps until Step or Resume
  kAwaitingVerdict,   // supervised: blocked until Approve, Override or Step
  kEnded,
};

struct Episode {
  std::string id;
  std::string task;
  std::string robot_id;
  std::string session_id;  // the controller session the episode runs on
  std::string camera;
  v1::EpisodeMode mode = v1::EPISODE_MODE_AUTONOMOUS;
  v1::RunEpisodeRequest request;
  v1::SkillLibrary library;
  std::set<std::string> library_skills;
  int max_frame_age_ms = 0;
  int command_timeout_ms = 0;
  int approval_timeout_ms = 0;
  int max_steps = 0;
  int64_t min_sequence = 0;  // the next decision frame's lower bound

  // Guarded by GatewayState::mu.
  v1::EpisodeReport report;
  RunnerPhase phase = RunnerPhase::kRunning;
  bool running = true;
  bool paused = false;
  int step_tokens = 0;
  std::string abort_reason;
  // Supervised mode: the pending decision and the operator's verdict.
  bool awaiting = false;
  bool verdict_busy = false;  // an Override is being stored
  std::string pending_decision;
  std::string pending_skill;
  std::optional<std::string> verdict_skill;
  bool verdict_overridden = false;
  std::string verdict_note;

  bool scripted() const { return mode == v1::EPISODE_MODE_EVALUATION || mode == v1::EPISODE_MODE_RECORD; }
  // Approve / Override / Step may give a verdict now.
  bool open_for_verdict() const { return awaiting && !verdict_busy && !verdict_skill; }
};

class GatewayState {
 public:
  GatewayState(GatewayOptions options, GatewayPeers peers);

  GatewayClock::time_point Now() const { return clock_(); }
  void Log(const std::string& fields) const;

  // ---- need mu held ----
  void EmitLocked(v1::EpisodeEvent event);
  v1::EpisodeEvent EventFor(const Episode& e, v1::EpisodeEventKind kind, int step, const std::string& detail) const;
  // Ends `c` once (later calls change nothing): frees its robot, logs, emits the event.
  void FinalizeLocked(CommandRecord* c, v1::CommandState state, const std::string& reason);
  // Sends EStopCommand ahead of anything queued, with a fresh id the controller acknowledges
  // (no-op while the robot is not connected).
  void SendStopLocked(RobotSession* robot, const std::string& reason);
  // Aborts the robot's command in flight and ends its session; the link goes to *to_close.
  void LoseSessionLocked(RobotSession* robot, const std::string& why,
                         std::vector<std::shared_ptr<ControllerLink>>* to_close);
  // Why the episode must stop now ("" = go on).
  std::string StopReasonLocked(const Episode& e, const std::function<bool()>& client_gone) const;
  std::shared_ptr<Episode> FindEpisodeLocked(const std::string& episode_id) const;

  // Waits (lock on mu) until pred() holds or `deadline` (on the injected clock) passes;
  // returns pred(). Wakes on every notification of `cv` and at least every kMaxSleep, for
  // what has no notification (a caller going away) and a test clock that jumps.
  template <typename Pred>
  bool WaitLocked(std::unique_lock<std::mutex>& lock, GatewayClock::time_point deadline, Pred pred) {
    while (!pred()) {
      const auto now = Now();
      if (now >= deadline) return false;
      cv.wait_for(lock, std::min<GatewayClock::duration>(deadline - now, kMaxSleep));
    }
    return true;
  }
  static constexpr std::chrono::milliseconds kMaxSleep{100};

  const GatewayOptions options;
  const GatewayPeers peers;

  std::mutex mu;
  std::condition_variable cv;  // any change: commands, robots, episodes, events
  bool shutdown = false;
  SessionTable sessions;
  CommandLedger ledger;
  EStopLatch latch;
  EventLog events;
  std::map<std::string, std::shared_ptr<Episode>> episodes;  // by episode id
  std::deque<std::string> episode_order;                     // for eviction of old reports
  int watchers = 0;                                          // WatchEpisode streams open
  static constexpr int kMaxWatchers = 64;
  // Command rows (final states) the store did not take when they happened, oldest first: they
  // go in before the next command's PENDING record, and no command is sent while they cannot
  // (EpisodeRunner::RecordAhead), so a store that comes back catches up before anything moves.
  std::deque<v1::CommandResult> unstored_commands;
  static constexpr size_t kMaxUnstoredCommands = 10000;

 private:
  std::function<GatewayClock::time_point()> clock_;
};

}  // namespace concepttree::services
