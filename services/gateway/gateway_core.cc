#include "services/gateway/gateway_core.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "services/common/log_fields.h"
#include "services/common/timestamp.h"
#include "services/gateway/episode_runner.h"

namespace concepttree::services {
namespace {

absl::Status NotFound(const std::string& id) {
  return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
}

absl::Status NotRunning(const std::string& id) {
  return absl::FailedPreconditionError(absl::StrCat("episode '", id, "' has ended"));
}

}  // namespace

namespace {

int64_t UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

GatewayCore::GatewayCore(GatewayOptions options, GatewayPeers peers) : state_(std::move(options), std::move(peers)) {
  if (!state_.options.estop_state_path.empty()) {
    std::string warning;
    state_.latch = EStopLatch::LoadOrLatchAll(state_.options.estop_state_path, &warning);
    if (!warning.empty()) state_.Log(LogFields({{"event", "estop_state_unreadable"}, {"error", warning}}));
    // A restored robot latch is listed (ListRobots) before the robot reconnects.
    for (const std::string& robot : state_.latch.LatchedRobots()) state_.sessions.FindOrAdd(robot, state_.Now());
    state_.Log(LogFields({{"event", "estop_state_loaded"},
                          {"path", state_.options.estop_state_path},
                          {"global", state_.latch.global()}}));
  }
  ticker_ = std::thread([this] { Ticker(); });
}

absl::Status GatewayCore::PersistLatchLocked(const EStopLatch& latch) {
  if (state_.options.estop_state_path.empty()) return absl::OkStatus();
  return util::WriteFileDurably(state_.options.estop_state_path, latch.ToJson());
}

GatewayCore::~GatewayCore() { Shutdown(); }

void GatewayCore::Shutdown() {
  std::vector<std::shared_ptr<ControllerLink>> to_close;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    if (!state_.shutdown) {
      state_.shutdown = true;
      for (const auto& [id, r] : state_.sessions.robots())
        if (r->connected()) state_.LoseSessionLocked(r.get(), "gateway shutting down", &to_close);
    }
  }
  state_.cv.notify_all();
  for (auto& l : to_close) l->Close(absl::UnavailableError("gateway shutting down"));
  if (ticker_.joinable() && ticker_.get_id() != std::this_thread::get_id()) ticker_.join();
}

// ---------------------------------------------------------------------------------------
// Sessions

absl::StatusOr<std::string> GatewayCore::Register(const v1::RegisterController& reg,
                                                  std::shared_ptr<ControllerLink> link) {
  if (absl::Status s = SessionTable::Validate(reg); !s.ok()) return s;
  std::string session;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    if (state_.shutdown) return absl::UnavailableError("gateway shutting down");
    auto opened = state_.sessions.Open(reg, std::move(link), state_.Now());
    if (!opened.ok()) return opened.status();
    RobotSession* r = *opened;
    session = r->session_id;
    v1::ControllerSessionResponse accepted;
    accepted.mutable_accepted()->set_session_id(session);
    accepted.mutable_accepted()->set_heartbeat_ms(state_.options.heartbeat_ms);
    accepted.mutable_accepted()->set_lost_after_ms(static_cast<int32_t>(state_.sessions.LostAfterMs(*r)));
    r->link->Send(accepted, false);
    if (state_.latch.Latched(r->robot_id)) {
      // A reconnecting robot learns at once that it must stay stopped.
      state_.SendStopLocked(r, state_.latch.StopMessage(r->robot_id));
    }
    state_.Log(LogFields({{"event", "controller_registered"},
                          {"robot_id", r->robot_id},
                          {"session_id", session},
                          {"skills", r->skills.size()},
                          {"heartbeat_ms", r->heartbeat_ms},
                          {"description", r->description}}));
  }
  state_.cv.notify_all();
  return session;
}

void GatewayCore::Disconnect(const std::string& session_id, const std::string& why) {
  std::vector<std::shared_ptr<ControllerLink>> to_close;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    RobotSession* r = state_.sessions.FindSession(session_id);
    if (!r) return;
    state_.LoseSessionLocked(r, why, &to_close);
  }
  state_.cv.notify_all();
  for (auto& l : to_close) l->Close(absl::OkStatus());
}

absl::Status GatewayCore::OnMessage(const std::string& session_id, const v1::ControllerSessionRequest& m) {
  std::lock_guard<std::mutex> lock(state_.mu);
  RobotSession* r = state_.sessions.FindSession(session_id);
  if (!r)
    return absl::FailedPreconditionError(
        absl::StrCat("session ", session_id, " is no longer active (lost or closed); reconnect and register again"));
  r->last_seen = state_.Now();
  absl::Status error;
  switch (m.kind_case()) {
    case v1::ControllerSessionRequest::kRegister:
      return absl::InvalidArgumentError("register may only be the first message of a session");
    case v1::ControllerSessionRequest::kHeartbeat:
      r->at_observation_pose = m.heartbeat().at_observation_pose();
      break;
    case v1::ControllerSessionRequest::kReady: {
      const auto& rd = m.ready();
      if (rd.episode_id().empty() || rd.episode_id() != r->episode_id) {
        state_.Log(LogFields({{"event", "stale_ready"}, {"robot_id", r->robot_id}, {"episode_id", rd.episode_id()}}));
        break;
      }
      r->ready = rd;
      r->at_observation_pose = rd.at_observation_pose();
      break;
    }
    case v1::ControllerSessionRequest::kUpdate:
      ApplyUpdateLocked(r, session_id, m.update(), &error);
      if (!error.ok()) return error;
      break;
    case v1::ControllerSessionRequest::kEstopAck:
      if (m.estop_ack().estop_id().empty() || m.estop_ack().estop_id() != r->estop_id) {
        state_.Log(LogFields({{"event", "stale_estop_ack"}, {"robot_id", r->robot_id},
                              {"estop_id", m.estop_ack().estop_id()}}));
        break;
      }
      if (!r->estop_acknowledged)
        state_.Log(LogFields({{"event", "estop_acknowledged"}, {"robot_id", r->robot_id}, {"estop_id", r->estop_id},
                              {"latency_ms", std::chrono::duration_cast<std::chrono::milliseconds>(
                                                 state_.Now() - r->estop_sent).count()}}));
      r->estop_acknowledged = true;
      break;
    default:
      return absl::InvalidArgumentError("empty ControllerSessionRequest (set register, update, heartbeat, ready or estop_ack)");
  }
  state_.cv.notify_all();
  return absl::OkStatus();
}

void GatewayCore::ApplyUpdateLocked(RobotSession* r, const std::string& session_id, const v1::CommandUpdate& u,
                                    absl::Status* error) {
  std::shared_ptr<CommandRecord> c = state_.ledger.Find(u.command_id());
  if (!c) {
    state_.Log(LogFields({{"event", "update_unknown_command"}, {"robot_id", r->robot_id},
                          {"command_id", u.command_id()}}));
    return;
  }
  if (c->result.session_id() != session_id) {
    state_.Log(LogFields({{"event", "update_other_session"}, {"robot_id", r->robot_id},
                          {"command_id", u.command_id()}}));
    return;
  }
  auto applied = CommandLedger::Apply(c.get(), u);
  if (!applied.ok()) {
    *error = applied.status();
    return;
  }
  if (*applied == CommandLedger::Update::kIgnored) return;
  if (*applied == CommandLedger::Update::kFinal) {
    r->at_observation_pose = u.at_observation_pose();
    state_.FinalizeLocked(c.get(), u.state(), u.reason());
    return;
  }
  if (auto e = state_.FindEpisodeLocked(c->result.episode_id())) {
    v1::EpisodeEvent ev = state_.EventFor(*e, v1::EPISODE_EVENT_COMMAND_UPDATE, c->result.step(), u.reason());
    ev.set_skill(c->result.skill());
    ev.set_command_id(c->result.command_id());
    ev.set_command_state(c->result.state());
    ev.set_progress(c->result.progress());
    state_.EmitLocked(std::move(ev));
  }
}

void GatewayCore::Ticker() {
  const int tick_ms = std::min(50, std::max(5, state_.options.heartbeat_ms / 4));
  auto next_beat = state_.Now();
  std::unique_lock<std::mutex> lock(state_.mu);
  while (!state_.shutdown) {
    // A periodic tick (heartbeats are due by time), woken early only by Shutdown.
    state_.cv.wait_for(lock, std::chrono::milliseconds(tick_ms), [&] { return state_.shutdown; });
    if (state_.shutdown) break;
    std::vector<std::shared_ptr<ControllerLink>> to_close;
    std::vector<std::string> lost_why;
    auto lose = [&](RobotSession* r, const std::string& why) {
      const size_t before = to_close.size();
      state_.LoseSessionLocked(r, why, &to_close);
      if (to_close.size() > before) lost_why.push_back(r->lost_reason);
    };
    const auto now = state_.Now();
    for (RobotSession* r : state_.sessions.Silent(now))
      lose(r, absl::StrCat("no message for ", SessionTable::SilentMs(*r, now), " ms (heartbeat ", r->heartbeat_ms,
                           " ms, lost after ", state_.sessions.LostAfterMs(*r), " ms)"));
    // A connected controller that does not confirm a stop in time is not trusted to have
    // stopped: its session ends, so nothing more is sent to it until it registers again.
    const auto ack_timeout = std::chrono::milliseconds(state_.options.estop_ack_timeout_ms);
    for (const auto& [id, r] : state_.sessions.robots()) {
      if (!r->connected() || r->estop_id.empty() || r->estop_acknowledged || now - r->estop_sent < ack_timeout)
        continue;
      lose(r.get(), absl::StrCat("did not acknowledge the e-stop within ", state_.options.estop_ack_timeout_ms, " ms"));
    }
    if (now >= next_beat) {
      next_beat = now + std::chrono::milliseconds(state_.options.heartbeat_ms);
      v1::ControllerSessionResponse hb;
      *hb.mutable_heartbeat()->mutable_time() = NowTimestamp();
      for (const auto& [id, r] : state_.sessions.robots()) {
        if (!r->connected() || !r->link || r->link->Send(hb, false)) continue;
        // The stream takes no more messages (the controller stopped reading, or it closed).
        lose(r.get(), "the controller stream takes no more messages");
      }
    }
    if (!to_close.empty()) {
      lock.unlock();
      state_.cv.notify_all();
      for (size_t i = 0; i < to_close.size(); ++i)
        to_close[i]->Close(absl::UnavailableError(
            absl::StrCat("session marked lost: ", i < lost_why.size() ? lost_why[i] : "silent")));
      lock.lock();
    }
  }
}

// ---------------------------------------------------------------------------------------
// Commands

absl::StatusOr<v1::CommandResult> GatewayCore::GetResult(const std::string& command_id) const {
  if (command_id.empty()) return absl::InvalidArgumentError("command_id is required");
  std::lock_guard<std::mutex> lock(state_.mu);
  return state_.ledger.Get(command_id);
}

absl::StatusOr<int> GatewayCore::ReconcileUnresolvedCommands() {
  if (!state_.peers.list_unresolved_commands || !state_.peers.put_command) return 0;
  auto open = state_.peers.list_unresolved_commands();
  if (!open.ok()) return open.status();
  int reconciled = 0;
  for (v1::CommandResult c : *open) {
    {
      // This process's own commands are live, not leftovers.
      std::lock_guard<std::mutex> lock(state_.mu);
      if (state_.ledger.Find(c.command_id())) continue;
    }
    const v1::CommandState was = c.state();
    c.set_state(v1::COMMAND_STATE_ABORTED);
    c.set_reason(absl::StrCat("the gateway restarted before this command's end was stored (it was ",
                              v1::CommandState_Name(was),
                              "); it is not resent; had it still been running, the controller stopped it when its "
                              "session ended"));
    *c.mutable_ended() = NowTimestamp();
    auto put = state_.peers.put_command(c);
    if (!put.ok()) return put.status();
    state_.Log(LogFields({{"event", "command_reconciled"}, {"command_id", c.command_id()},
                          {"episode_id", c.episode_id()}, {"robot_id", c.robot_id()},
                          {"was", v1::CommandState_Name(was)}}));
    ++reconciled;
  }
  return reconciled;
}

int GatewayCore::OpenWatchers() const {
  std::lock_guard<std::mutex> lock(state_.mu);
  return state_.watchers;
}

std::vector<v1::RobotInfo> GatewayCore::ListRobots() const {
  std::lock_guard<std::mutex> lock(state_.mu);
  const auto now = state_.Now();
  std::vector<v1::RobotInfo> out;
  for (const auto& [id, r] : state_.sessions.robots()) {
    v1::RobotInfo info;
    info.set_robot_id(id);
    for (const auto& s : r->skills) info.add_skills(s);
    info.set_connected(r->connected());
    info.set_estopped(state_.latch.Latched(id));
    info.set_estop_reason(state_.latch.Reason(id));
    info.set_estop_acknowledged(!r->estop_id.empty() && r->estop_acknowledged);
    info.set_at_observation_pose(r->at_observation_pose);
    info.set_session_id(r->session_id);
    info.set_description(r->description);
    info.set_episode_id(r->episode_id);
    info.set_last_seen_ms_ago(SessionTable::SilentMs(*r, now));
    for (const auto& t : r->tasks) info.add_tasks(t);
    info.set_command_id(r->command_id);
    out.push_back(std::move(info));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Safety

int GatewayCore::EStop(const std::string& robot_id, const std::string& reason_in) {
  const std::string reason = reason_in.empty() ? "e-stop requested" : reason_in;
  int canceled = 0;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    std::vector<RobotSession*> targets;
    state_.latch.Latch(robot_id, reason, UnixMs());
    // The stop goes out whatever happens to the file; a latch that could not be written is
    // logged (it holds until this process ends).
    if (absl::Status saved = PersistLatchLocked(state_.latch); !saved.ok())
      state_.Log(LogFields({{"event", "estop_persist_failed"}, {"error", std::string(saved.message())}}));
    if (robot_id.empty()) {
      for (const auto& [id, r] : state_.sessions.robots()) targets.push_back(r.get());
    } else {
      // Latched before it ever connects; past the robot table's cap only the latch records it.
      if (RobotSession* r = state_.sessions.FindOrAdd(robot_id, state_.Now())) targets.push_back(r);
    }
    for (RobotSession* r : targets) {
      state_.SendStopLocked(r, reason);
      if (!r->command_id.empty()) {
        auto c = state_.ledger.Find(r->command_id);
        if (c && !c->final()) {
          state_.FinalizeLocked(c.get(), v1::COMMAND_STATE_CANCELED, absl::StrCat("e-stop: ", reason));
          ++canceled;
        }
      }
      r->at_observation_pose = false;  // the arm stops where it is
      if (auto e = state_.FindEpisodeLocked(r->episode_id)) state_.EmitLocked(state_.EventFor(*e, v1::EPISODE_EVENT_ESTOP, -1, reason));
    }
    state_.Log(LogFields({{"event", "estop"}, {"robot_id", robot_id.empty() ? "*" : robot_id}, {"reason", reason},
                          {"canceled", canceled}}));
  }
  state_.cv.notify_all();
  return canceled;
}

absl::Status GatewayCore::ResetEStop(const std::string& robot_id, const std::string& operator_id,
                                     const std::string& reason) {
  if (operator_id.empty())
    return absl::InvalidArgumentError("operator_id is required: an e-stop reset is recorded with who made it");
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    if (absl::Status s = state_.latch.CheckReset(robot_id); !s.ok()) return s;
    if (!robot_id.empty() && !state_.sessions.FindRobot(robot_id) && !state_.latch.Latched(robot_id))
      return absl::NotFoundError(absl::StrCat("robot '", robot_id, "' is unknown to the gateway"));
    EStopLatch next = state_.latch;
    next.Reset(robot_id, operator_id, reason, UnixMs());
    if (absl::Status saved = PersistLatchLocked(next); !saved.ok())
      return absl::UnavailableError(
          absl::StrCat("the e-stop stays latched: its reset could not be recorded: ", saved.message()));
    state_.latch = std::move(next);
    state_.Log(LogFields({{"event", "estop_reset"}, {"robot_id", robot_id.empty() ? "*" : robot_id},
                          {"operator_id", operator_id}, {"reason", reason}}));
  }
  state_.cv.notify_all();
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------
// Events

absl::Status GatewayCore::Watch(const v1::WatchEpisodeRequest& req,
                                const std::function<bool(const v1::EpisodeEvent&)>& on_event,
                                const std::function<bool()>& client_gone) {
  const std::string& filter = req.episode_id();
  int64_t cursor = req.after_sequence();
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    if (!filter.empty() && !state_.episodes.count(filter)) return NotFound(filter);
    if (state_.watchers >= GatewayState::kMaxWatchers)
      return absl::ResourceExhaustedError(absl::StrCat(GatewayState::kMaxWatchers,
                                                       " watchers are already open; close one and watch again"));
    ++state_.watchers;
    if (filter.empty() && cursor == 0) cursor = state_.events.last_sequence();  // watching everything: from now on
  }
  struct Leave {
    GatewayState* state;
    ~Leave() {
      std::lock_guard<std::mutex> lock(state->mu);
      --state->watchers;
    }
  } leave{&state_};
  while (true) {
    std::vector<v1::EpisodeEvent> batch;
    bool episode_done = false;
    {
      std::unique_lock<std::mutex> lock(state_.mu);
      // Woken by every event; at least every 200 ms to notice a caller that went away.
      state_.cv.wait_for(lock, std::chrono::milliseconds(200),
                         [&] { return state_.shutdown || state_.events.last_sequence() > cursor; });
      if (state_.shutdown) return absl::UnavailableError("gateway shutting down");
      batch = state_.events.After(&cursor, filter);
      if (!filter.empty()) {
        auto e = state_.FindEpisodeLocked(filter);
        episode_done = !e || !e->running;
      }
    }
    for (const auto& ev : batch) {
      if (!on_event(ev)) return absl::OkStatus();
      if (!filter.empty() && ev.kind() == v1::EPISODE_EVENT_ENDED) return absl::OkStatus();
    }
    if (episode_done) return absl::OkStatus();  // its "ended" event was already delivered or evicted
    if (client_gone && client_gone()) return absl::OkStatus();
  }
}

// ---------------------------------------------------------------------------------------
// Episodes

absl::StatusOr<v1::EpisodeReport> GatewayCore::RunEpisode(const v1::RunEpisodeRequest& req,
                                                          const std::function<bool()>& client_gone) {
  auto e = EpisodeRunner::Start(&state_, req);
  if (!e.ok()) return e.status();
  EpisodeRunner runner(&state_, *e, client_gone);
  const EpisodeOutcome outcome = runner.Run();
  return runner.Finish(outcome);
}

absl::StatusOr<v1::EpisodeReport> GatewayCore::GetEpisodeReport(const std::string& id) const {
  if (id.empty()) return absl::InvalidArgumentError("episode_id is required");
  std::lock_guard<std::mutex> lock(state_.mu);
  auto e = state_.FindEpisodeLocked(id);
  if (!e) return NotFound(id);
  return e->report;
}

absl::StatusOr<RunnerPhase> GatewayCore::EpisodePhase(const std::string& id) const {
  std::lock_guard<std::mutex> lock(state_.mu);
  auto e = state_.FindEpisodeLocked(id);
  if (!e) return NotFound(id);
  return e->phase;
}

absl::StatusOr<std::shared_ptr<Episode>> GatewayCore::RunningLocked(const std::string& id) const {
  auto e = state_.FindEpisodeLocked(id);
  if (!e) return NotFound(id);
  if (!e->running) return NotRunning(id);
  return e;
}

void GatewayCore::VerdictLocked(Episode* e, const std::string& skill, bool overridden, const std::string& note,
                                v1::EpisodeEventKind kind, const std::string& detail) {
  e->verdict_skill = skill;
  e->verdict_overridden = overridden;
  e->verdict_note = note;
  v1::EpisodeEvent ev = state_.EventFor(*e, kind, e->report.steps_size(), detail);
  ev.set_skill(skill);
  ev.set_decision_id(e->pending_decision);
  state_.EmitLocked(std::move(ev));
}

absl::StatusOr<v1::StepOutcome> GatewayCore::Step(const std::string& id, const std::function<bool()>& client_gone) {
  if (id.empty()) return absl::InvalidArgumentError("episode_id is required");
  std::unique_lock<std::mutex> lock(state_.mu);
  auto running = RunningLocked(id);
  if (!running.ok()) return running.status();
  std::shared_ptr<Episode> e = *running;
  const int before = e->report.steps_size();
  if (e->open_for_verdict()) {
    VerdictLocked(e.get(), e->pending_skill, false, "", v1::EPISODE_EVENT_APPROVED, "approved by Step");
  } else if (e->paused) {
    ++e->step_tokens;
  } else {
    return absl::FailedPreconditionError(absl::StrCat(
        "episode '", id, "' is running; Pause it first (or Step a supervised episode while it awaits approval)"));
  }
  state_.cv.notify_all();
  while (e->report.steps_size() <= before && e->running) {
    if (client_gone && client_gone()) return absl::CancelledError("caller went away");
    state_.WaitLocked(lock, state_.Now() + GatewayState::kMaxSleep,
                      [&] { return e->report.steps_size() > before || !e->running; });
  }
  if (e->report.steps_size() > before) return e->report.steps(before);
  return absl::FailedPreconditionError(
      absl::StrCat("episode '", id, "' ended before the step completed: ", e->report.end_reason()));
}

absl::StatusOr<v1::ApproveResponse> GatewayCore::Approve(const v1::ApproveRequest& req) {
  if (req.episode_id().empty()) return absl::InvalidArgumentError("episode_id is required");
  std::lock_guard<std::mutex> lock(state_.mu);
  auto running = RunningLocked(req.episode_id());
  if (!running.ok()) return running.status();
  Episode* e = running->get();
  if (!e->open_for_verdict())
    return absl::FailedPreconditionError(absl::StrCat("episode '", req.episode_id(), "' (", ModeName(e->mode),
                                                      ") is not waiting for approval"));
  if (!req.decision_id().empty() && req.decision_id() != e->pending_decision)
    return absl::FailedPreconditionError(absl::StrCat("the pending decision is ", e->pending_decision, ", not ",
                                                      req.decision_id(), "; nothing approved"));
  VerdictLocked(e, e->pending_skill, false, "", v1::EPISODE_EVENT_APPROVED,
                absl::StrCat("approved by ", req.operator_id().empty() ? "operator" : req.operator_id()));
  v1::ApproveResponse out;
  out.set_decision_id(e->pending_decision);
  out.set_skill(e->pending_skill);
  return out;
}

absl::StatusOr<v1::OverrideResponse> GatewayCore::Override(const v1::OverrideRequest& req) {
  if (req.episode_id().empty()) return absl::InvalidArgumentError("episode_id is required");
  if (req.skill().empty()) return absl::InvalidArgumentError("skill is required");
  std::shared_ptr<Episode> e;
  v1::Override o;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    auto running = RunningLocked(req.episode_id());
    if (!running.ok()) return running.status();
    e = *running;
    if (!e->open_for_verdict())
      return absl::FailedPreconditionError(absl::StrCat("episode '", req.episode_id(), "' (", ModeName(e->mode),
                                                        ") is not waiting for approval; nothing to override"));
    if (!req.decision_id().empty() && req.decision_id() != e->pending_decision)
      return absl::FailedPreconditionError(absl::StrCat("the pending decision is ", e->pending_decision, ", not ",
                                                        req.decision_id(), "; nothing overridden"));
    if (!e->library_skills.count(req.skill()))
      return absl::InvalidArgumentError(absl::StrCat("skill '", req.skill(), "' is not in the skill library of task '",
                                                     e->task, "': ", absl::StrJoin(e->library_skills, ", ")));
    const RobotSession* r = state_.sessions.FindRobot(e->robot_id);
    if (r && !r->skills.count(req.skill()))
      return absl::FailedPreconditionError(absl::StrCat("the controller of robot '", e->robot_id,
                                                        "' did not register skill '", req.skill(), "'"));
    e->verdict_busy = true;
    o.set_decision_id(e->pending_decision);
  }
  o.set_skill(req.skill());
  o.set_reason(req.reason());
  o.set_operator_id(req.operator_id());
  *o.mutable_time() = NowTimestamp();
  auto stored = state_.peers.put_override(o);
  std::lock_guard<std::mutex> lock(state_.mu);
  e->verdict_busy = false;
  state_.cv.notify_all();
  if (!stored.ok()) return stored.status();
  if (!e->awaiting)
    return absl::FailedPreconditionError(absl::StrCat("override ", stored->override_id(),
                                                      " is stored, but the episode stopped waiting before it could "
                                                      "be executed: ", e->report.end_reason()));
  VerdictLocked(e.get(), req.skill(), true,
                absl::StrCat("override ", stored->override_id(), req.reason().empty() ? "" : ": ", req.reason()),
                v1::EPISODE_EVENT_OVERRIDE,
                absl::StrCat("'", e->pending_skill, "' replaced by '", req.skill(), "'",
                             req.operator_id().empty() ? "" : " by ", req.operator_id()));
  v1::OverrideResponse out;
  out.set_override_id(stored->override_id());
  return out;
}

absl::Status GatewayCore::Pause(const std::string& id) {
  std::lock_guard<std::mutex> lock(state_.mu);
  auto running = RunningLocked(id);
  if (!running.ok()) return running.status();
  Episode* e = running->get();
  if (!e->paused) {
    e->paused = true;
    state_.EmitLocked(state_.EventFor(*e, v1::EPISODE_EVENT_PAUSED, -1, "pauses after the current command"));
  }
  return absl::OkStatus();
}

absl::Status GatewayCore::Resume(const std::string& id) {
  std::lock_guard<std::mutex> lock(state_.mu);
  auto running = RunningLocked(id);
  if (!running.ok()) return running.status();
  Episode* e = running->get();
  if (e->paused) {
    e->paused = false;
    e->step_tokens = 0;
    state_.EmitLocked(state_.EventFor(*e, v1::EPISODE_EVENT_RESUMED, -1, ""));
  }
  return absl::OkStatus();
}

absl::Status GatewayCore::AbortEpisode(const std::string& id, const std::string& reason) {
  std::lock_guard<std::mutex> lock(state_.mu);
  auto running = RunningLocked(id);
  if (!running.ok()) return running.status();
  Episode* e = running->get();
  e->abort_reason = reason.empty() ? "by operator" : reason;
  state_.EmitLocked(state_.EventFor(*e, v1::EPISODE_EVENT_ABORTING, -1, e->abort_reason));
  return absl::OkStatus();
}

}  // namespace concepttree::services
