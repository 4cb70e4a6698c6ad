// The robot gateway's logic, without gRPC: controller sessions (registration, heartbeats
// both ways, lost detection), the command table (UUID ids, per-session sequence numbers,
// one command in flight per robot, states ACCEPTED → EXECUTING → SUCCEEDED / ABORTED /
// CANCELED, results kept for GetResult), the e-stop latch, and the episode runner
// (autonomous / evaluation / supervised / record) with pause, step, approve, override and
// an event stream. docs/ROBOT.md describes the protocol.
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
// intervals (at least min_lost_after_ms) is marked lost: its command is ABORTED and it
// gets nothing more.
//
// Thread-safety: all methods are thread-safe. One mutex guards the tables; peers are
// called without holding it. ControllerLink methods are called with the mutex held
// (Send) or not (Close) and must never call back into the core.
#pragma once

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
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/gateway.pb.h"
#include "concepttree/v1/ingest.pb.h"
#include "concepttree/v1/policy.pb.h"

namespace concepttree::services {

// The gateway's end of one controller stream (the gRPC reactor, or a fake in tests).
class ControllerLink {
 public:
  virtual ~ControllerLink() = default;
  // Queues a message for the controller without blocking; `urgent` puts it ahead of
  // queued messages (e-stop). False when the stream is closed.
  virtual bool Send(const v1::GatewayMessage& message, bool urgent) = 0;
  // Ends the stream with `status` once queued messages are written. Idempotent.
  virtual void Close(const absl::Status& status) = 0;
};

// The services the episode runner calls. Each returns a Status naming the call.
struct GatewayPeers {
  // store.GetSkillLibrary.
  std::function<absl::StatusOr<v1::SkillLibrary>(const std::string& task)> get_skill_library;
  // store.CreateEpisode (decisions and frames of the episode refer to it).
  std::function<absl::StatusOr<v1::Episode>(const v1::Episode&)> create_episode;
  // ingest.GetLatestFrame.
  std::function<absl::StatusOr<v1::Frame>(const v1::GetLatestFrameRequest&)> latest_frame;
  // policy.Predict (the policy stores the decision).
  std::function<absl::StatusOr<v1::Decision>(const v1::PredictRequest&)> predict;
  // store.PutOverride.
  std::function<absl::StatusOr<v1::Override>(const v1::Override&)> put_override;
  // store.PutCommand: every command's outcome (and every refusal to send one). Unset: not
  // stored (tests of the gateway alone).
  std::function<absl::StatusOr<v1::CommandResult>(const v1::CommandResult&)> put_command;
  // store.PutEpisodeReport: the final report when an episode ends. Unset: not stored.
  std::function<absl::StatusOr<v1::EpisodeReport>(const v1::EpisodeReport&)> put_report;
};

struct GatewayOptions {
  // Heartbeat interval the gateway sends and asks controllers for.
  int heartbeat_ms = 1000;
  // A session is lost after this many controller heartbeat intervals without a message,
  // and never before min_lost_after_ms (a loaded host can stall a thread for a while).
  int lost_after_heartbeats = 3;
  int min_lost_after_ms = 2000;
  // Defaults of RunEpisodeRequest fields left at 0.
  int default_max_frame_age_ms = 2000;
  int default_command_timeout_ms = 30000;
  int default_approval_timeout_ms = 60000;
  // How long to wait for the arm at the observation pose (and for EpisodeReady).
  int observation_timeout_ms = 15000;
  // How long to wait for a camera frame newer than the last command's end.
  int frame_wait_ms = 5000;
  // How long to wait for that frame to be stored (frame_id set) before deciding anyway.
  int stored_frame_wait_ms = 1500;
  // After a cancel (deadline, abort), how long the controller has to confirm.
  int cancel_grace_ms = 3000;
  // Bounded memory: results, events and episode reports kept.
  size_t max_results = 100000;
  size_t max_events = 20000;
  size_t max_reports = 1000;
  // One structured log line (JSON fields without braces); may be empty.
  std::function<void(const std::string& json_fields)> log;
};

// "move(mango, fridge)" -> {"mango", "fridge"}; "" for a name without arguments.
std::vector<std::string> SkillArguments(const std::string& skill);
bool IsFinalState(v1::CommandState state);
std::string ModeName(v1::EpisodeMode mode);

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
  absl::Status OnMessage(const std::string& session_id, const v1::ControllerMessage& message);
  // The stream ended; its command (if any) is ABORTED. Idempotent.
  void Disconnect(const std::string& session_id, const std::string& why);

  // ---- commands ----
  // NOT_FOUND for an unknown id. The same answer every time once final.
  absl::StatusOr<v1::CommandResult> GetResult(const std::string& command_id) const;
  std::vector<v1::RobotInfo> ListRobots() const;

  // ---- safety ----
  // Latches the e-stop of `robot_id` (empty: every robot, also ones that connect later),
  // sends EStopCommand ahead of anything queued and marks commands in flight CANCELED.
  // Returns how many were canceled. Works for robots that are not connected.
  int EStop(const std::string& robot_id, const std::string& reason);
  // FAILED_PRECONDITION when a global e-stop is latched and `robot_id` is not empty.
  absl::Status ResetEStop(const std::string& robot_id, const std::string& operator_id);

  // ---- episodes ----
  // Runs to the end (step limit, task complete, failure, abort, e-stop). Errors before the
  // first step (unknown robot, latched e-stop, missing skill library ...) are returned as
  // a Status; later ones end the episode and are in the report's end_reason.
  // `client_gone` is polled; when it turns true the episode is aborted.
  absl::StatusOr<v1::EpisodeReport> RunEpisode(const v1::RunEpisodeRequest& request,
                                               const std::function<bool()>& client_gone);
  absl::StatusOr<v1::EpisodeReport> GetEpisodeReport(const std::string& episode_id) const;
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
  using Clock = std::chrono::steady_clock;
  struct Robot;
  struct Command;
  struct Episode;

  void Ticker();
  void Log(const std::string& fields) const;
  // All *Locked methods need mu_ held.
  Robot* FindRobotLocked(const std::string& robot_id);
  bool EStoppedLocked(const Robot& robot) const;
  void FinalizeLocked(Command* c, v1::CommandState state, const std::string& reason);
  void LoseSessionLocked(Robot* robot, const std::string& why, std::vector<std::shared_ptr<ControllerLink>>* to_close);
  void EmitLocked(v1::EpisodeEvent event);
  v1::EpisodeEvent EventFor(const Episode& e, const std::string& kind, int step, const std::string& detail) const;
  // Why the episode must stop now ("" = go on).
  std::string StopReasonLocked(const Episode& e, const std::function<bool()>& client_gone) const;
  Command* InsertCommandLocked(std::unique_ptr<Command> c);
  int64_t LostAfterMs(const Robot& robot) const;

  // Runner pieces (called without mu_ held unless named *Locked).
  absl::StatusOr<v1::EpisodeReady> BeginOnController(Episode* e, const std::function<bool()>& client_gone);
  absl::Status WaitObservationPose(Episode* e, const std::function<bool()>& client_gone);
  absl::StatusOr<v1::Frame> FetchFrame(Episode* e, const std::function<bool()>& client_gone);
  int64_t LatestSequence(const Episode& e);
  // Sends one command and waits for its final state.
  v1::CommandResult Execute(Episode* e, const std::string& skill, const std::string& decision_id, int step,
                            const std::function<bool()>& client_gone);
  // Supervised mode: waits for Approve / Override. Returns the skill to execute.
  absl::StatusOr<std::string> AwaitVerdict(Episode* e, v1::StepOutcome* outcome,
                                           const std::function<bool()>& client_gone);
  void EndEpisode(Episode* e, const std::string& reason);
  // Persists a command's final state through peers_.put_command (a few tries; a failure is
  // logged and counted as an episode event, the robot is never held up by bookkeeping).
  void StoreCommand(Episode* e, const v1::CommandResult& c);
  // Persists the final report (same tries and failure handling as StoreCommand).
  void StoreReport(Episode* e);
  absl::Status RunSteps(Episode* e, const std::function<bool()>& client_gone, std::string* end_reason);

  const GatewayOptions options_;
  const GatewayPeers peers_;

  mutable std::mutex mu_;
  std::condition_variable cv_;  // any change: commands, robots, episodes, events
  bool shutdown_ = false;
  std::map<std::string, std::unique_ptr<Robot>> robots_;          // by robot id
  std::map<std::string, std::string> session_robot_;              // session id -> robot id
  std::map<std::string, std::unique_ptr<Command>> commands_;      // by command id
  std::deque<std::string> command_order_;                         // for eviction of old results
  std::map<std::string, std::shared_ptr<Episode>> episodes_;      // by episode id
  std::deque<std::string> episode_order_;
  std::deque<v1::EpisodeEvent> events_;
  int64_t next_event_ = 1;
  bool global_estop_ = false;
  std::string global_estop_reason_;
  std::thread ticker_;
};

}  // namespace concepttree::services
