// The robot gateway's logic, without gRPC: a thin façade over its rooms, each in its own
// file:
//   SessionTable   controller sessions: registration, heartbeats both ways, lost detection;
//   CommandLedger  UUID command ids, per-session sequence numbers, states ACCEPTED →
//                  EXECUTING → SUCCEEDED / ABORTED / CANCELED, results kept for GetResult;
//   EStopLatch     per-robot and global e-stop latch;
//   EventLog       the episode events and their watchers;
//   EpisodeRunner  the episode loop, with one SkillChooser per mode (autonomous /
//                  evaluation / supervised / record), pause, step, approve and override.
// GatewayState holds them and the one mutex. docs/ROBOT.md describes the protocol.
//
//   GatewayCore core(options, peers);                  // peers: store, ingest, policy calls
//   // the ControllerSession handler, per stream:
//   ASSIGN_OR_RETURN(std::string session, core.Register(reg, link));
//   RETURN_IF_ERROR(core.OnMessage(session, message)); // every later message
//   core.Disconnect(session, "stream closed");
//   // an operator:
//   ASSIGN_OR_RETURN(v1::EpisodeReport r, core.RunEpisode(request, client_gone));
//   core.EStop("panda-1", "operator pressed stop");     // latches until ResetEStop
//
// Guarantees: a command is written to at most one stream, once, with a sequence number
// larger than every earlier one of that session, and only after the robot's previous
// command reached a final state; it is never sent while the robot's e-stop is latched,
// when its skill is outside the task's skill library or the controller's registered
// skills, or when its decision frame is older than max_frame_age_ms. A final state never
// changes; later updates are ignored. A controller silent for lost_after_heartbeats
// intervals (at least min_lost_after_ms, on GatewayOptions::clock) is marked lost: its
// command is ABORTED and it gets nothing more.
//
// Thread-safety: all methods are thread-safe. One mutex guards the tables; peers are
// called without holding it. ControllerLink methods are called with the mutex held
// (Send) or not (Close) and must never call back into the core.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/gateway/gateway_options.h"
#include "services/gateway/gateway_state.h"

namespace concepttree::services {

class GatewayCore {
 public:
  GatewayCore(GatewayOptions options, GatewayPeers peers);
  ~GatewayCore();
  GatewayCore(const GatewayCore&) = delete;
  GatewayCore& operator=(const GatewayCore&) = delete;

  // Aborts running episodes and closes every session (UNAVAILABLE). Idempotent.
  void Shutdown();

  // ---- controller sessions ----
  // First message of a stream. INVALID_ARGUMENT for a bad registration; ALREADY_EXISTS
  // while the robot has a live session. Sends SessionAccepted (and EStopCommand when the
  // robot's e-stop is latched) on `link`. Returns the session id.
  absl::StatusOr<std::string> Register(const v1::RegisterController& registration,
                                       std::shared_ptr<ControllerLink> link);
  // Every later message. INVALID_ARGUMENT for a protocol violation (the stream should end).
  absl::Status OnMessage(const std::string& session_id, const v1::ControllerSessionRequest& message);
  // The stream ended; its command (if any) is ABORTED. Idempotent.
  void Disconnect(const std::string& session_id, const std::string& why);

  // ---- commands ----
  // NOT_FOUND for an unknown id. The same answer every time once final.
  absl::StatusOr<v1::CommandResult> GetResult(const std::string& command_id) const;
  std::vector<v1::RobotInfo> ListRobots() const;
  // After a restart: every command the store still holds as not ended (PENDING, SENT,
  // ACCEPTED, EXECUTING) was left by an earlier gateway process. None is resent; each is
  // recorded ABORTED with the reason (a controller stops a skill whose session ends).
  // Returns how many were reconciled; the store's error when it cannot be read or written.
  absl::StatusOr<int> ReconcileUnresolvedCommands();
  // WatchEpisode streams open now (at most GatewayState::kMaxWatchers).
  int OpenWatchers() const;

  // ---- safety ----
  // Latches the e-stop of `robot_id` (empty: every robot, also ones that connect later),
  // sends EStopCommand ahead of anything queued and marks commands in flight CANCELED.
  // Returns how many were canceled. Works for robots that are not connected.
  int EStop(const std::string& robot_id, const std::string& reason);
  // FAILED_PRECONDITION when a global e-stop is latched and `robot_id` is not empty.
  // Clears a latch (see EStopLatch) once the clearing is recorded: INVALID_ARGUMENT without an
  // operator, UNAVAILABLE (still latched) when the e-stop state file cannot be written.
  absl::Status ResetEStop(const std::string& robot_id, const std::string& operator_id, const std::string& reason = "");


  // ---- episodes ----
  // Runs to the end (step limit, task complete, failure, abort, e-stop). Errors before the
  // first step (unknown robot, latched e-stop, missing skill library ...) are returned as
  // a Status; later ones end the episode and are in the report's end_reason.
  // `client_gone` is polled; when it turns true the episode is aborted.
  absl::StatusOr<v1::EpisodeReport> RunEpisode(const v1::RunEpisodeRequest& request,
                                               const std::function<bool()>& client_gone);
  absl::StatusOr<v1::EpisodeReport> GetEpisodeReport(const std::string& episode_id) const;
  // Where the episode's runner is (paused between steps, awaiting a verdict ...).
  absl::StatusOr<RunnerPhase> EpisodePhase(const std::string& episode_id) const;
  // A paused episode runs one step; a supervised one awaiting approval is approved. Waits
  // for that step's outcome.
  absl::StatusOr<v1::StepOutcome> Step(const std::string& episode_id, const std::function<bool()>& client_gone);
  absl::StatusOr<v1::ApproveResponse> Approve(const v1::ApproveRequest& request);
  // Stores the override (store.PutOverride) before answering.
  absl::StatusOr<v1::OverrideResponse> Override(const v1::OverrideRequest& request);
  absl::Status Pause(const std::string& episode_id);
  absl::Status Resume(const std::string& episode_id);
  absl::Status AbortEpisode(const std::string& episode_id, const std::string& reason);
  // Calls on_event for each matching event until on_event returns false, client_gone
  // turns true, or (for a named episode) after its "ended" event.
  absl::Status Watch(const v1::WatchEpisodeRequest& request,
                     const std::function<bool(const v1::EpisodeEvent&)>& on_event,
                     const std::function<bool()>& client_gone);

 private:
  // Heartbeats to every controller, and lost detection.
  void Ticker();
  void ApplyUpdateLocked(RobotSession* robot, const std::string& session_id, const v1::CommandUpdate& update,
                         absl::Status* error);
  // The running episode `episode_id`, or NOT_FOUND / FAILED_PRECONDITION (ended). mu held.
  absl::StatusOr<std::shared_ptr<Episode>> RunningLocked(const std::string& episode_id) const;
  // Gives the pending supervised decision its verdict and emits the event. mu held.
  void VerdictLocked(Episode* e, const std::string& skill, bool overridden, const std::string& note,
                     v1::EpisodeEventKind kind, const std::string& detail);
  // Writes `latch` to GatewayOptions::estop_state_path durably (OK when no path). mu held.
  absl::Status PersistLatchLocked(const EStopLatch& latch);

  mutable GatewayState state_;
  std::thread ticker_;
};

}  // namespace concepttree::services
