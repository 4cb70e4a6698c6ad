// One episode, step by step: the arm at the observation pose, a frame newer than the last
// command, the decision, the mode's skill (SkillChooser), the checks before anything moves,
// the command and its outcome, until the step limit, task complete, a failure, an abort or
// an e-stop. docs/ROBOT.md describes the protocol with the controller.
//
//   ASSIGN_OR_RETURN(std::shared_ptr<Episode> e, EpisodeRunner::Start(&state, request));
//   EpisodeRunner runner(&state, e, client_gone);
//   const EpisodeOutcome outcome = runner.Run();
//   v1::EpisodeReport report = runner.Finish(outcome);
//
// Called without state->mu held; the runner takes it for each look at the tables.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "services/gateway/gateway_state.h"
#include "services/gateway/skill_chooser.h"

namespace concepttree::services {

// How an episode ended.
struct EpisodeOutcome {
  std::string end_reason;  // "task complete", "step limit (3) reached", "step 1: ..."
  bool completed = false;  // the controller reported the task complete
};

class EpisodeRunner {
 public:
  // Checks the request, the task's skill library and the robot, registers the episode on
  // the robot and in the store, emits "started". Errors before the first step are returned.
  static absl::StatusOr<std::shared_ptr<Episode>> Start(GatewayState* state, const v1::RunEpisodeRequest& request);

  // `client_gone` is polled; when it turns true the episode is aborted.
  EpisodeRunner(GatewayState* state, std::shared_ptr<Episode> episode, std::function<bool()> client_gone);
  ~EpisodeRunner();

  // Runs the steps; every step's outcome is in the report as it happens.
  EpisodeOutcome Run();
  // Ends the episode (controller told, "ended" event, report stored); the final report.
  v1::EpisodeReport Finish(const EpisodeOutcome& outcome);

 private:
  // Start's pieces.
  static absl::StatusOr<std::shared_ptr<Episode>> Configure(GatewayState* state, const v1::RunEpisodeRequest& req);
  static absl::Status Claim(GatewayState* state, const std::shared_ptr<Episode>& e);
  static absl::Status CreateInStore(GatewayState* state, const std::shared_ptr<Episode>& e);

  absl::StatusOr<v1::EpisodeReady> BeginOnController();
  void WarmUp();
  // The pause gate before each step: "" to go on, else why the episode stops.
  std::string WaitForTurn();
  // One step; an outcome when the episode ends with it. `*again`: the step is to run again
  // (its command was not sent because the store would not record it, and the store is back).
  std::optional<EpisodeOutcome> RunStep(int step, bool* again);
  // After a command the store would not record: the episode pauses until the store takes
  // `rejected`'s row, an operator resumes or steps it, or store_pause_ms passes. "" to run the
  // step again, else why the episode ends.
  std::string PauseForTheStore(int step, const v1::CommandResult& rejected);
  absl::Status WaitObservationPose();
  absl::StatusOr<v1::Frame> FetchFrame();
  absl::Status Decide(const v1::Frame& frame, const std::string& expected, v1::StepOutcome* out);
  // Why `skill` must not be sent ("" = send it).
  // "" or why `skill` must not be sent: outside the library or the controller's skills, or a
  // decision frame (out->frame_age_ms(), taken at the decision) older than max_frame_age_ms.
  std::string CheckBeforeSending(const std::string& skill, v1::StepOutcome* out);
  void RecordRejection(const std::string& skill, const std::string& reject, v1::StepOutcome* out);
  // Sends the command and waits for its end; the controller's first answer time goes to timings.
  v1::CommandResult Execute(const std::string& skill, const std::string& decision_id, int step,
                            v1::DecisionTimings* timings);
  void AwaitFinalLocked(std::unique_lock<std::mutex>& lock, CommandRecord* c, RobotSession* robot);
  void AddStep(const v1::StepOutcome& out);
  int64_t LatestSequence();
  // Persist through put_command / put_report (a few tries; a failure is logged and is an
  // episode event, the robot is never held up by bookkeeping).
  void StoreCommand(const v1::CommandResult& c);
  // The command written to the store ahead of sending (PENDING), with the same retries as
  // StoreCommand; OK when the gateway runs without a store (put_command unset).
  absl::Status RecordAhead(const v1::CommandResult& c);
  // Stores GatewayState::unstored_commands, oldest first; the first failure, the rest kept.
  absl::Status FlushUnstoredCommands();
  // Writes c's PENDING record with `lock` released; true when c may be sent, else c is
  // finalized REJECTED (no record, a stop, a reconnect) or already final. mu held on entry and exit.
  bool RecordAheadLocked(std::unique_lock<std::mutex>& lock, CommandRecord* c);
  void StoreReport();

  GatewayState* const state_;
  const std::shared_ptr<Episode> e_;
  const std::function<bool()> client_gone_;
  std::unique_ptr<SkillChooser> chooser_;
  bool record_refused_ = false;  // the last command's PENDING record was refused by the store
  int store_pauses_ = 0;
};

}  // namespace concepttree::services
