// What every room of the gateway shares: the controller link, the peer calls, the options
// (with the injectable clock) and small helpers. gateway_core.h describes the whole.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/gateway.pb.h"
#include "concepttree/v1/ingest.pb.h"
#include "concepttree/v1/policy.pb.h"

namespace concepttree::services {

using GatewayClock = std::chrono::steady_clock;

// The gateway's end of one controller stream (the gRPC reactor, or a fake in tests).
class ControllerLink {
 public:
  virtual ~ControllerLink() = default;
  // Queues a message for the controller without blocking; `urgent` puts it ahead of
  // queued messages (e-stop). False when the stream is closed.
  virtual bool Send(const v1::ControllerSessionResponse& message, bool urgent) = 0;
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
  std::function<absl::StatusOr<v1::GetLatestFrameResponse>(const v1::GetLatestFrameRequest&)> latest_frame;
  // policy.Predict (the policy stores the decision and says where its time went).
  std::function<absl::StatusOr<v1::PredictResponse>(const v1::PredictRequest&)> predict;
  // store.PutOverride.
  std::function<absl::StatusOr<v1::Override>(const v1::Override&)> put_override;
  // store.PutCommand: every command's outcome (and every refusal to send one). Unset: not
  // stored (tests of the gateway alone).
  std::function<absl::StatusOr<v1::CommandResult>(const v1::CommandResult&)> put_command;
  // store.ListCommands(unresolved_only): every command not yet ended, for reconciliation at
  // start. Unset: nothing to reconcile.
  std::function<absl::StatusOr<std::vector<v1::CommandResult>>()> list_unresolved_commands;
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
  // How long to wait for that frame to be stored (frame_id set) before deciding anyway. 0: decide
  // at once; the decision names the frame's stream position and the store links the two when
  // ingest stores the frame (schema v6), so the decision does not wait for a commit.
  int stored_frame_wait_ms = 0;
  // After a cancel (deadline, abort), how long the controller has to confirm.
  int cancel_grace_ms = 3000;
  // A command the store would not record is not sent, and its episode pauses: the step runs
  // again, on a fresh frame, once the store takes records again (tried every 250 ms) or an
  // operator resumes or steps it. Past this long, or after kMaxStorePauses pauses in one
  // episode, the episode ends with the reason. 0: it ends at once.
  int store_pause_ms = 10000;
  static constexpr int kMaxStorePauses = 5;
  // How long a connected controller has to acknowledge an e-stop (EStopAcknowledged) before
  // its session is dropped as lost.
  int estop_ack_timeout_ms = 2000;
  // Bounded memory: results, events and episode reports kept.
  size_t max_results = 100000;
  size_t max_events = 20000;
  size_t max_reports = 1000;
  // File that keeps the e-stop latch across restarts (written durably on every latch and
  // reset, read at start; unreadable = every robot latched). Empty: the latch lives in memory
  // only (tests of the gateway alone).
  std::string estop_state_path;
  // One structured log line (JSON fields without braces); may be empty.
  std::function<void(const std::string& json_fields)> log;
  // The monotonic clock of heartbeats, lost detection and every deadline. Unset:
  // std::chrono::steady_clock::now. Waits still sleep in real time, at most 100 ms at once,
  // so a test clock that jumps ahead is noticed within that.
  std::function<GatewayClock::time_point()> clock;
};

// "move(mango, fridge)" -> {"mango", "fridge"}; "" for a name without arguments.
std::vector<std::string> SkillArguments(const std::string& skill);
bool IsFinalState(v1::CommandState state);
std::string ModeName(v1::EpisodeMode mode);
// "succeeded", "aborted", ... as in log lines and end reasons.
std::string StateWord(v1::CommandState state);

}  // namespace concepttree::services
