// EpisodeRunner's start and finish: the checks before the first step, the episode's
// registration (robot, store), the end, and the store writes of commands and reports.
#include <algorithm>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/identifier.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"
#include "services/common/log_fields.h"
#include "services/gateway/episode_runner.h"

namespace concepttree::services {
namespace {

constexpr char kDefaultCamera[] = "side";
// Upper bounds of a RunEpisodeRequest (0 = the default, which is far below each).
constexpr int64_t kMaxEpisodeSteps = 1000;
constexpr int64_t kMaxFrameAgeMs = 60 * 1000;              // a decision on a frame a minute old is no decision
constexpr int64_t kMaxCommandTimeoutMs = 10 * 60 * 1000;   // one skill
constexpr int64_t kMaxApprovalTimeoutMs = 60 * 60 * 1000;  // an operator's verdict

// A few tries for a store write: transient failures (unavailable, deadline, overload) are
// retried with a short back-off; a refusal does not get better by retrying.
template <typename T>
absl::Status PersistWithRetries(const std::function<absl::StatusOr<T>()>& put) {
  absl::Status last;
  for (int attempt = 0; attempt < 3; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::milliseconds(100 * attempt));
    auto stored = put();
    if (stored.ok()) return absl::OkStatus();
    last = stored.status();
    if (last.code() != absl::StatusCode::kUnavailable && last.code() != absl::StatusCode::kDeadlineExceeded &&
        last.code() != absl::StatusCode::kResourceExhausted)
      break;
  }
  return last;
}

absl::Status CheckRequest(const v1::RunEpisodeRequest& req) {
  if (req.task().empty()) return absl::InvalidArgumentError("task is required");
  if (req.robot_id().empty()) return absl::InvalidArgumentError("robot_id is required");
  if (!v1::EpisodeMode_IsValid(req.mode()))
    return absl::InvalidArgumentError(absl::StrCat("mode has unknown value ", req.mode()));
  if (req.max_steps() < 0 || req.max_frame_age_ms() < 0 || req.command_timeout_ms() < 0 ||
      req.approval_timeout_ms() < 0)
    return absl::InvalidArgumentError("max_steps and the *_ms limits must be >= 0 (0 = default)");
  const auto too_large = [](const char* field, int64_t value, int64_t limit) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is ", value, "; at most ", limit));
  };
  if (req.max_steps() > kMaxEpisodeSteps) return too_large("max_steps", req.max_steps(), kMaxEpisodeSteps);
  if (req.max_frame_age_ms() > kMaxFrameAgeMs)
    return too_large("max_frame_age_ms", req.max_frame_age_ms(), kMaxFrameAgeMs);
  if (req.command_timeout_ms() > kMaxCommandTimeoutMs)
    return too_large("command_timeout_ms", req.command_timeout_ms(), kMaxCommandTimeoutMs);
  if (req.approval_timeout_ms() > kMaxApprovalTimeoutMs)
    return too_large("approval_timeout_ms", req.approval_timeout_ms(), kMaxApprovalTimeoutMs);
  if (!req.episode_id().empty()) RETURN_IF_ERROR(util::CheckIdentifier("episode_id", req.episode_id()));
  RETURN_IF_ERROR(util::CheckIdentifier("robot_id", req.robot_id()));
  if (!req.camera_id().empty()) RETURN_IF_ERROR(util::CheckIdentifier("camera_id", req.camera_id()));
  if (req.has_gate()) {
    const v1::UncertaintyGate& g = req.gate();
    if (!(g.min_margin() >= 0 && g.min_margin() <= 1))
      return absl::InvalidArgumentError(absl::StrCat("gate.min_margin is ", g.min_margin(), "; it must be in [0, 1]"));
    if (!(g.min_confidence() == 0 || (g.min_confidence() >= 0.5 && g.min_confidence() <= 1)))
      return absl::InvalidArgumentError(
          absl::StrCat("gate.min_confidence is ", g.min_confidence(), "; it must be 0 (not checked) or in [0.5, 1]"));
    const bool gates = g.min_margin() > 0 || g.min_confidence() > 0;
    if (gates && req.mode() != v1::EPISODE_MODE_SUPERVISED && req.mode() != v1::EPISODE_MODE_AUTONOMOUS &&
        req.mode() != v1::EPISODE_MODE_UNSPECIFIED)
      return absl::InvalidArgumentError("gate is for supervised and autonomous episodes (evaluation and record mode "
                                        "run the expert sequence)");
  }
  return absl::OkStatus();
}

absl::Status CheckLibrary(const Episode& e) {
  const std::string& task = e.task;
  if (e.library_skills.empty())
    return absl::FailedPreconditionError(absl::StrCat("the skill library of task '", task, "' is empty"));
  if (e.scripted() && e.library.expert_sequence_size() == 0)
    return absl::FailedPreconditionError(
        absl::StrCat("task '", task, "' has no expert sequence; ", ModeName(e.mode), " mode executes it"));
  for (const auto& s : e.library.expert_sequence())
    if (!e.library_skills.count(s))
      return absl::FailedPreconditionError(absl::StrCat("the expert sequence of task '", task, "' names '", s,
                                                        "', which is not in its skill library"));
  return absl::OkStatus();
}

absl::Status CheckRobot(const GatewayState& state, const Episode& e, const RobotSession* r) {
  const std::string& id = e.robot_id;
  if (!r || !r->connected()) {
    const std::vector<std::string> connected = state.sessions.ConnectedIds();
    return absl::FailedPreconditionError(absl::StrCat(
        "robot '", id, "' has no controller session; start its controller first (connected: ",
        connected.empty() ? "none" : absl::StrJoin(connected, ", "), ")"));
  }
  if (state.latch.Latched(id))
    return absl::FailedPreconditionError(
        absl::StrCat("the e-stop of robot '", id, "' is latched (", state.latch.Reason(id), "); ResetEStop first"));
  if (!r->episode_id.empty())
    return absl::FailedPreconditionError(
        absl::StrCat("robot '", id, "' is running episode ", r->episode_id, "; one episode per robot at a time"));
  if (!r->tasks.empty() && std::find(r->tasks.begin(), r->tasks.end(), e.task) == r->tasks.end())
    return absl::FailedPreconditionError(absl::StrCat("the controller of robot '", id, "' runs task(s) ",
                                                      absl::StrJoin(r->tasks, ", "), ", not '", e.task, "'"));
  if (e.scripted())
    for (const auto& s : e.library.expert_sequence())
      if (!r->skills.count(s))
        return absl::FailedPreconditionError(absl::StrCat("the controller of robot '", id,
                                                          "' did not register skill '", s, "' of the expert sequence"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::shared_ptr<Episode>> EpisodeRunner::Start(GatewayState* state, const v1::RunEpisodeRequest& req) {
  auto e = Configure(state, req);
  if (!e.ok()) return e.status();
  if (absl::Status s = Claim(state, *e); !s.ok()) return s;
  if (absl::Status s = CreateInStore(state, *e); !s.ok()) return s;
  std::shared_ptr<Episode> ep = *e;
  {
    std::lock_guard<std::mutex> lock(state->mu);
    state->EmitLocked(state->EventFor(*ep, v1::EPISODE_EVENT_STARTED, -1,
                                      absl::StrCat(ModeName(ep->mode), " episode of ", ep->task, " on ", ep->robot_id,
                                                   ", at most ", ep->max_steps, " steps")));
  }
  state->Log(LogFields({{"event", "episode_started"}, {"episode_id", ep->id}, {"task", ep->task},
                        {"robot_id", ep->robot_id}, {"mode", ModeName(ep->mode)}, {"max_steps", ep->max_steps}}));
  return ep;
}

absl::StatusOr<std::shared_ptr<Episode>> EpisodeRunner::Configure(GatewayState* state,
                                                                  const v1::RunEpisodeRequest& req) {
  if (absl::Status s = CheckRequest(req); !s.ok()) return s;
  const GatewayOptions& o = state->options;
  auto e = std::make_shared<Episode>();
  e->request = req;
  e->mode = req.mode() == v1::EPISODE_MODE_UNSPECIFIED ? v1::EPISODE_MODE_AUTONOMOUS : req.mode();
  e->id = req.episode_id().empty() ? util::NewUuid() : req.episode_id();
  e->task = req.task();
  e->robot_id = req.robot_id();
  e->camera = req.camera_id().empty() ? kDefaultCamera : req.camera_id();
  e->max_frame_age_ms = req.max_frame_age_ms() > 0 ? req.max_frame_age_ms() : o.default_max_frame_age_ms;
  e->command_timeout_ms = req.command_timeout_ms() > 0 ? req.command_timeout_ms() : o.default_command_timeout_ms;
  e->approval_timeout_ms = req.approval_timeout_ms() > 0 ? req.approval_timeout_ms() : o.default_approval_timeout_ms;
  auto lib = state->peers.get_skill_library(req.task());
  if (!lib.ok())
    return absl::FailedPreconditionError(absl::StrCat("cannot run an episode of task '", req.task(),
                                                      "' without its skill library: ", lib.status().message()));
  e->library = *lib;
  for (const auto& s : lib->skills()) e->library_skills.insert(s.name());
  if (absl::Status s = CheckLibrary(*e); !s.ok()) return s;
  const int expert = lib->expert_sequence_size();
  e->max_steps = req.max_steps() > 0 ? req.max_steps() : (e->scripted() ? expert : std::max(2 * expert, 1));
  if (e->scripted()) e->max_steps = std::min(e->max_steps, expert);
  e->report.set_episode_id(e->id);
  e->report.set_task(e->task);
  e->report.set_mode(e->mode);
  e->report.set_robot_id(e->robot_id);
  e->report.set_running(true);
  e->report.set_expert_steps(expert);
  return e;
}

absl::Status EpisodeRunner::Claim(GatewayState* state, const std::shared_ptr<Episode>& e) {
  std::lock_guard<std::mutex> lock(state->mu);
  if (state->shutdown) return absl::UnavailableError("gateway shutting down");
  RobotSession* r = state->sessions.FindRobot(e->robot_id);
  if (absl::Status s = CheckRobot(*state, *e, r); !s.ok()) return s;
  if (state->episodes.count(e->id))
    return absl::AlreadyExistsError(absl::StrCat("episode ", e->id, " already exists; episode ids are unique"));
  e->session_id = r->session_id;
  r->episode_id = e->id;
  r->ready.reset();
  state->episodes[e->id] = e;
  state->episode_order.push_back(e->id);
  while (state->episode_order.size() > state->options.max_reports) {
    auto it = state->episodes.find(state->episode_order.front());
    if (it != state->episodes.end() && it->second->running) break;
    if (it != state->episodes.end()) state->episodes.erase(it);
    state->episode_order.pop_front();
  }
  return absl::OkStatus();
}

// The store's episode row: decisions and frames of the episode refer to it.
absl::Status EpisodeRunner::CreateInStore(GatewayState* state, const std::shared_ptr<Episode>& e) {
  v1::Episode se;
  se.set_episode_id(e->id);
  se.set_task(e->task);
  se.set_split(e->request.split().empty() ? ModeName(e->mode) : e->request.split());
  se.set_seed(e->request.seed());
  se.set_robot_id(e->robot_id);
  se.set_provenance(absl::StrCat("gateway ", ModeName(e->mode), " episode"));
  if (e->scripted())  // the executed skills are known in advance: the expert sequence
    for (int i = 0; i < e->max_steps; ++i) {
      auto* st = se.add_steps();
      st->set_index(i);
      st->set_skill(e->library.expert_sequence(i));
      st->set_num_frames(50);
    }
  auto created = state->peers.create_episode(se);
  if (created.ok()) return absl::OkStatus();
  std::lock_guard<std::mutex> lock(state->mu);
  RobotSession* r = state->sessions.FindRobot(e->robot_id);
  if (r && r->episode_id == e->id) r->episode_id.clear();
  state->episodes.erase(e->id);
  return absl::Status(created.status().code(),
                      absl::StrCat("cannot record episode ", e->id, ": ", created.status().message()));
}

v1::EpisodeReport EpisodeRunner::Finish(const EpisodeOutcome& outcome) {
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    Episode* e = e_.get();
    e->running = false;
    e->awaiting = false;
    e->phase = RunnerPhase::kEnded;
    if (outcome.completed) e->report.set_completed(true);
    e->report.set_running(false);
    e->report.set_end_reason(outcome.end_reason);
    if (e->mode == v1::EPISODE_MODE_EVALUATION && e->report.expert_steps() > 0)
      e->report.set_completion_rate(static_cast<double>(e->report.correct_prefix()) / e->report.expert_steps());
    RobotSession* r = state_->sessions.FindRobot(e->robot_id);
    if (r && r->episode_id == e->id) {
      r->episode_id.clear();
      r->ready.reset();
      if (r->link && r->session_id == e->session_id) {
        v1::ControllerSessionResponse m;
        m.mutable_end_episode()->set_episode_id(e->id);
        m.mutable_end_episode()->set_reason(outcome.end_reason);
        r->link->Send(m, false);
      }
    }
    state_->EmitLocked(state_->EventFor(*e, v1::EPISODE_EVENT_ENDED, -1, outcome.end_reason));
    state_->Log(LogFields({{"event", "episode_ended"}, {"episode_id", e->id}, {"reason", outcome.end_reason},
                           {"steps", e->report.steps_size()}, {"completed", e->report.completed()},
                           {"completion_rate", e->report.completion_rate()}}));
  }
  // The episode's last rows in before its report: a store that is back within ~10 s catches up.
  for (int i = 0; i < 20 && state_->peers.put_command && !FlushUnstoredCommands().ok(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  StoreReport();
  std::lock_guard<std::mutex> lock(state_->mu);
  return e_->report;
}

absl::Status EpisodeRunner::RecordAhead(const v1::CommandResult& c) {
  if (!state_->peers.put_command) return absl::OkStatus();
  if (absl::Status s = FlushUnstoredCommands(); !s.ok())
    return absl::Status(s.code(), absl::StrCat("an earlier command's final state is not stored yet: ", s.message()));
  return PersistWithRetries<v1::CommandResult>([&] { return state_->peers.put_command(c); });
}

absl::Status EpisodeRunner::FlushUnstoredCommands() {
  while (true) {
    v1::CommandResult next;
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      if (state_->unstored_commands.empty()) return absl::OkStatus();
      next = state_->unstored_commands.front();
    }
    const absl::Status s = PersistWithRetries<v1::CommandResult>([&] { return state_->peers.put_command(next); });
    if (!s.ok()) return s;
    std::lock_guard<std::mutex> lock(state_->mu);
    if (!state_->unstored_commands.empty() && state_->unstored_commands.front().command_id() == next.command_id())
      state_->unstored_commands.pop_front();
    state_->Log(LogFields({{"event", "command_stored_late"}, {"command_id", next.command_id()}}));
  }
}

void EpisodeRunner::StoreCommand(const v1::CommandResult& c) {
  if (!state_->peers.put_command) return;
  const absl::Status last =
      PersistWithRetries<v1::CommandResult>([&] { return state_->peers.put_command(c); });
  if (last.ok()) return;
  state_->Log(LogFields({{"event", "command_not_stored"}, {"command_id", c.command_id()}, {"episode_id", e_->id},
                         {"error", std::string(last.message())}}));
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->unstored_commands.push_back(c);  // retried before the next command is sent
  if (state_->unstored_commands.size() > GatewayState::kMaxUnstoredCommands) state_->unstored_commands.pop_front();
  v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_STORE_ERROR, c.step(),
                                         absl::StrCat("command ", c.command_id(), " not stored: ", last.ToString()));
  ev.set_command_id(c.command_id());
  state_->EmitLocked(std::move(ev));
}

void EpisodeRunner::StoreReport() {
  if (!state_->peers.put_report) return;
  v1::EpisodeReport report;
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    report = e_->report;
  }
  const absl::Status last =
      PersistWithRetries<v1::EpisodeReport>([&] { return state_->peers.put_report(report); });
  if (last.ok()) return;
  state_->Log(LogFields({{"event", "report_not_stored"}, {"episode_id", e_->id},
                         {"error", std::string(last.message())}}));
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->EmitLocked(
      state_->EventFor(*e_, v1::EPISODE_EVENT_STORE_ERROR, -1, absl::StrCat("episode report not stored: ", last.ToString())));
}

}  // namespace concepttree::services
