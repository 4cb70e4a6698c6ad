#include "services/gateway/episode_runner.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/util/elapsed.h"
#include "common/util/uuid.h"
#include "services/common/log_fields.h"
#include "services/common/timestamp.h"

namespace concepttree::services {
namespace {

// An ingest that answers at once is asked again this often; one that waits (push) is asked
// for at most kFrameWaitSlice at a time.
constexpr std::chrono::milliseconds kFramePoll{15};
constexpr std::chrono::milliseconds kFrameWaitSlice{250};

void SetWallIn(google::protobuf::Timestamp* ts, int ms) {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                      (std::chrono::system_clock::now() + std::chrono::milliseconds(ms)).time_since_epoch())
                      .count();
  ts->set_seconds(ns / 1000000000);
  ts->set_nanos(static_cast<int32_t>(ns % 1000000000));
}

// Milliseconds since a wall-clock timestamp (0 when unset).
double AgeMs(const google::protobuf::Timestamp& ts) {
  if (ts.seconds() == 0 && ts.nanos() == 0) return 0;
  const int64_t then = ts.seconds() * 1000000000 + ts.nanos();
  const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  return static_cast<double>(now - then) / 1e6;
}

bool Retryable(absl::StatusCode code) {
  return code == absl::StatusCode::kNotFound || code == absl::StatusCode::kUnavailable ||
         code == absl::StatusCode::kFailedPrecondition || code == absl::StatusCode::kDeadlineExceeded;
}

}  // namespace

EpisodeRunner::EpisodeRunner(GatewayState* state, std::shared_ptr<Episode> episode, std::function<bool()> client_gone)
    : state_(state), e_(std::move(episode)), client_gone_(std::move(client_gone)) {
  chooser_ = MakeSkillChooser(state_, e_.get(), client_gone_);
}

EpisodeRunner::~EpisodeRunner() = default;

EpisodeOutcome EpisodeRunner::Run() {
  auto ready = BeginOnController();
  if (!ready.ok()) return {std::string(ready.status().message())};
  if (!ready->ok()) return {absl::StrCat("the controller refused the episode: ", ready->reason())};
  e_->min_sequence = ready->observation_sequence() > 0 ? ready->observation_sequence() : LatestSequence() + 1;
  if (chooser_->wants_decision()) WarmUp();
  for (int step = 0; step < e_->max_steps;) {
    if (std::string stop = WaitForTurn(); !stop.empty()) return {stop};
    bool again = false;
    if (std::optional<EpisodeOutcome> end = RunStep(step, &again)) return *end;
    if (!again) ++step;
  }
  return {absl::StrCat("step limit (", e_->max_steps, ") reached")};
}

absl::StatusOr<v1::EpisodeReady> EpisodeRunner::BeginOnController() {
  std::unique_lock<std::mutex> lock(state_->mu);
  RobotSession* r = state_->sessions.FindRobot(e_->robot_id);
  std::string stop = state_->StopReasonLocked(*e_, client_gone_);
  if (!stop.empty()) return absl::FailedPreconditionError(stop);
  v1::ControllerSessionResponse m;
  auto* b = m.mutable_begin_episode();
  b->set_episode_id(e_->id);
  b->set_task(e_->task);
  b->set_seed(e_->request.seed());
  b->set_mode(e_->mode);
  if (!r->link->Send(m, false)) return absl::UnavailableError("controller stream closed");
  const auto deadline = state_->Now() + std::chrono::milliseconds(state_->options.observation_timeout_ms);
  auto ready = [&] { return r->ready && r->ready->episode_id() == e_->id; };
  state_->WaitLocked(lock, deadline, [&] {
    stop = state_->StopReasonLocked(*e_, client_gone_);
    return !stop.empty() || ready();
  });
  if (!stop.empty()) return absl::FailedPreconditionError(stop);
  if (!ready())
    return absl::DeadlineExceededError(absl::StrCat("the controller of robot '", e_->robot_id,
                                                    "' did not confirm the episode start (EpisodeReady) within ",
                                                    state_->options.observation_timeout_ms, " ms"));
  return *r->ready;
}

// A dry run (not stored, no episode history) makes the concept and policy services load
// the active model now, so that loading it does not age the first decision frame past
// max_frame_age_ms. Errors surface with the first real decision.
void EpisodeRunner::WarmUp() {
  v1::GetLatestFrameRequest q;
  q.set_robot_id(e_->robot_id);
  q.set_camera_id(e_->camera);
  if (auto f = state_->peers.latest_frame(q); f.ok()) {
    v1::PredictRequest p;
    p.set_task(e_->task);
    *p.mutable_frame() = f->frame();
    p.mutable_frame()->set_frame_id(0);
    p.set_robot_id(e_->robot_id);
    p.set_dry_run(true);
    (void)state_->peers.predict(p);
  }
}

std::string EpisodeRunner::WaitForTurn() {
  std::unique_lock<std::mutex> lock(state_->mu);
  while (true) {
    const std::string stop = state_->StopReasonLocked(*e_, client_gone_);
    if (!stop.empty()) return stop;
    if (!e_->paused) break;
    if (e_->step_tokens > 0) {
      --e_->step_tokens;
      break;
    }
    e_->phase = RunnerPhase::kPaused;
    state_->WaitLocked(lock, GatewayClock::time_point::max(), [&] {
      return !e_->paused || e_->step_tokens > 0 || !state_->StopReasonLocked(*e_, client_gone_).empty();
    });
  }
  e_->phase = RunnerPhase::kRunning;
  return "";
}

std::string EpisodeRunner::PauseForTheStore(int step, const v1::CommandResult& rejected) {
  const std::string why = absl::StrCat("step ", step, ": the store did not take the command's record; nothing moved");
  if (state_->options.store_pause_ms <= 0 || !state_->peers.put_command) return rejected.reason();
  if (++store_pauses_ > GatewayOptions::kMaxStorePauses)
    return absl::StrCat(rejected.reason(), " (", GatewayOptions::kMaxStorePauses, " pauses for the store already)");
  std::unique_lock<std::mutex> lock(state_->mu);
  const bool paused_before = e_->paused;
  e_->paused = true;
  e_->phase = RunnerPhase::kPaused;
  state_->EmitLocked(state_->EventFor(
      *e_, v1::EPISODE_EVENT_PAUSED, step,
      absl::StrCat(why, "; the step runs again on a fresh frame when the store takes records (up to ",
                   state_->options.store_pause_ms, " ms), or on Resume or Step")));
  const auto give_up = state_->Now() + std::chrono::milliseconds(state_->options.store_pause_ms);
  std::string stop, back;
  bool store_back = false;
  while (true) {
    stop = state_->StopReasonLocked(*e_, client_gone_);
    if (!stop.empty()) break;
    if (!e_->paused || e_->step_tokens > 0) {
      back = "an operator resumed it";
      break;
    }
    lock.unlock();
    // The refused command's final row: an ended command stored again is a no-op, so this is
    // also the probe that the store takes records again.
    const bool stored = state_->peers.put_command(rejected).ok();
    lock.lock();
    if (stored) {
      back = "the store takes records again";
      store_back = true;
      break;
    }
    if (state_->Now() >= give_up) break;
    state_->WaitLocked(lock, std::min(give_up, state_->Now() + std::chrono::milliseconds(250)), [&] {
      return !state_->StopReasonLocked(*e_, client_gone_).empty() || !e_->paused || e_->step_tokens > 0;
    });
  }
  if (back.empty()) {
    if (!stop.empty()) return stop;
    return absl::StrCat(rejected.reason(), "; the store did not come back within ", state_->options.store_pause_ms,
                        " ms");
  }
  // The store's return lifts only this pause (an operator's own pause stays); a Resume has
  // cleared it already, and a Step's token is used by the next turn.
  if (store_back) e_->paused = paused_before;
  state_->EmitLocked(state_->EventFor(*e_, v1::EPISODE_EVENT_RESUMED, step, absl::StrCat(back, "; step ", step, " again")));
  return "";
}

std::optional<EpisodeOutcome> EpisodeRunner::RunStep(int step, bool* again) {
  v1::StepOutcome out;
  out.set_step(step);
  const auto& expert = e_->library.expert_sequence();
  const std::string expected = step < expert.size() ? expert[step] : "";
  if (e_->scripted()) out.set_expected_skill(expected);
  const auto end_with = [&](const std::string& why) -> std::optional<EpisodeOutcome> {
    AddStep(out);
    return EpisodeOutcome{absl::StrCat("step ", step, ": ", why)};
  };

  // 1. The arm at the observation pose; 2. a frame captured after the last command.
  if (absl::Status s = WaitObservationPose(); !s.ok()) return EpisodeOutcome{std::string(s.message())};
  auto frame = FetchFrame();
  if (!frame.ok()) return EpisodeOutcome{absl::StrCat("step ", step, ": ", frame.status().message())};
  out.set_frame_id(frame->frame_id());
  out.set_frame_sequence(frame->sequence());
  out.mutable_timings()->set_ingest_ms(frame->ingest_ms());
  out.mutable_timings()->set_frame_wait_ms(AgeMs(frame->receive_time()));
  // 3. The decision; the frame's age is taken now, before any wait for an operator's verdict.
  if (chooser_->wants_decision())
    if (absl::Status s = Decide(*frame, expected, &out); !s.ok())
      return EpisodeOutcome{absl::StrCat("step ", step, ": ", s.message())};
  out.set_frame_age_ms(AgeMs(frame->receive_time().seconds() ? frame->receive_time() : frame->capture_time()));
  // 4. The skill to execute.
  auto skill = chooser_->Choose(expected, &out);
  if (!skill.ok()) return end_with(std::string(skill.status().message()));
  out.set_executed_skill(*skill);
  // 5. Checks before anything moves.
  if (const std::string reject = CheckBeforeSending(*skill, &out); !reject.empty()) {
    RecordRejection(*skill, reject, &out);
    return end_with(reject);
  }
  // 6. The command and its outcome.
  record_refused_ = false;
  const v1::CommandResult res = Execute(*skill, out.decision_id(), step, out.mutable_timings());
  StoreCommand(res);
  if (record_refused_ && res.state() == v1::COMMAND_STATE_REJECTED) {
    // Nothing moved. The step is decided again once the store is back (the refused command's
    // row and this decision stay in the store's audit).
    const std::string why = PauseForTheStore(step, res);
    *again = why.empty();
    if (*again) return std::nullopt;
    out.set_command_id(res.command_id());
    out.set_command_state(res.state());
    out.set_reason(res.reason());
    return end_with(why);
  }
  out.set_command_id(res.command_id());
  out.set_command_state(res.state());
  if (!res.reason().empty()) out.set_reason(res.reason());
  out.set_task_complete(res.task_complete());
  AddStep(out);
  if (res.state() != v1::COMMAND_STATE_SUCCEEDED)
    return EpisodeOutcome{absl::StrCat("step ", step, ": '", *skill, "' ", StateWord(res.state()),
                                       res.reason().empty() ? "" : ": ", res.reason())};
  e_->min_sequence = res.observation_sequence() > 0 ? res.observation_sequence() : LatestSequence() + 1;
  if (res.task_complete()) return EpisodeOutcome{"task complete", /*completed=*/true};
  if (e_->scripted() && step + 1 >= expert.size()) return EpisodeOutcome{"expert sequence executed"};
  return std::nullopt;
}

absl::Status EpisodeRunner::WaitObservationPose() {
  std::unique_lock<std::mutex> lock(state_->mu);
  const auto deadline = state_->Now() + std::chrono::milliseconds(state_->options.observation_timeout_ms);
  std::string stop;
  const RobotSession* r = state_->sessions.FindRobot(e_->robot_id);
  state_->WaitLocked(lock, deadline, [&] {
    stop = state_->StopReasonLocked(*e_, client_gone_);
    return !stop.empty() || r->at_observation_pose;
  });
  if (!stop.empty()) return absl::FailedPreconditionError(stop);
  if (r->at_observation_pose) return absl::OkStatus();
  return absl::DeadlineExceededError(absl::StrCat("the arm of robot '", e_->robot_id,
                                                  "' is not at the observation pose after ",
                                                  state_->options.observation_timeout_ms, " ms"));
}

absl::StatusOr<v1::Frame> EpisodeRunner::FetchFrame() {
  const GatewayOptions& o = state_->options;
  v1::GetLatestFrameRequest q;
  q.set_robot_id(e_->robot_id);
  q.set_camera_id(e_->camera);
  q.set_max_age_ms(e_->max_frame_age_ms);
  q.set_min_sequence(e_->min_sequence);
  const auto deadline = state_->Now() + std::chrono::milliseconds(o.frame_wait_ms);
  absl::Status last = absl::DeadlineExceededError("no answer");
  std::optional<v1::Frame> unstored;
  std::optional<GatewayClock::time_point> first_fresh;  // when an acceptable frame first showed up
  while (true) {
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      const std::string stop = state_->StopReasonLocked(*e_, client_gone_);
      if (!stop.empty()) return absl::FailedPreconditionError(stop);
    }
    // Push: ingest holds the call until the frame is there (and stored), in slices so that a
    // stop is seen within kFrameWaitSlice.
    const auto now = state_->Now();
    const auto stored_left =
        first_fresh ? std::chrono::milliseconds(o.stored_frame_wait_ms) - (now - *first_fresh)
                    : std::chrono::milliseconds(o.stored_frame_wait_ms);
    const auto whole_ms = [](GatewayClock::duration d) {
      return std::max<int64_t>(0, std::chrono::duration_cast<std::chrono::milliseconds>(d).count());
    };
    q.set_wait_ms(whole_ms(std::min<GatewayClock::duration>(kFrameWaitSlice, deadline - now)));
    q.set_stored_wait_ms(whole_ms(stored_left));
    const auto asked = state_->Now();
    auto f = state_->peers.latest_frame(q);
    const bool answered_at_once = state_->Now() - asked < kFramePoll;
    if (f.ok()) {
      // With stored_frame_wait_ms > 0, prefer a stored frame (frame_id in the step record too),
      // but do not let a slow store age the decision: wait at most that long after a fresh
      // frame appeared, and not at all for a frame ingest does not store.
      if (!first_fresh) first_fresh = state_->Now();
      const v1::Frame& fr = f->frame();
      if (fr.frame_id() > 0 || !f->will_be_stored() ||
          state_->Now() - *first_fresh >= std::chrono::milliseconds(o.stored_frame_wait_ms))
        return fr;
      unstored = fr;
    } else {
      if (!Retryable(f.status().code())) return f.status();
      last = f.status();
    }
    if (state_->Now() >= deadline) {
      if (unstored) return *unstored;
      return absl::UnavailableError(absl::StrCat("no fresh frame from ", e_->robot_id, "/", e_->camera,
                                                 " (sequence >= ", e_->min_sequence, ", at most ", e_->max_frame_age_ms,
                                                 " ms old) within ", o.frame_wait_ms, " ms: ", last.message()));
    }
    if (!answered_at_once) continue;
    // An ingest that does not wait (an older one, or an error it answers at once): poll.
    // Woken early by a stop (abort, e-stop, lost controller); checked at the top.
    std::unique_lock<std::mutex> lock(state_->mu);
    state_->WaitLocked(lock, state_->Now() + kFramePoll,
                       [&] { return !state_->StopReasonLocked(*e_, client_gone_).empty(); });
  }
}

absl::Status EpisodeRunner::Decide(const v1::Frame& frame, const std::string& expected, v1::StepOutcome* out) {
  v1::PredictRequest p;
  p.set_task(e_->task);
  *p.mutable_frame() = frame;
  p.set_episode_id(e_->id);
  p.set_robot_id(e_->robot_id);
  p.set_step(out->step());
  if (e_->mode == v1::EPISODE_MODE_EVALUATION) p.set_expected_skill(expected);
  const auto asked = std::chrono::steady_clock::now();
  auto r = state_->peers.predict(p);
  if (!r.ok()) return absl::Status(r.status().code(), absl::StrCat("policy decision failed: ", r.status().message()));
  // The policy's hops join ingest_ms and frame_wait_ms, which RunStep set from the frame.
  out->mutable_timings()->MergeFrom(r->timings());
  out->mutable_timings()->set_predict_ms(util::MillisecondsSince(asked));
  const v1::Decision* d = &r->decision();
  out->set_decision_id(d->decision_id());
  out->set_predicted_skill(d->skill());
  out->set_min_margin(d->min_margin());
  out->set_path_confidence(d->path_confidence());
  const v1::UncertaintyGate& gate = e_->request.gate();
  const bool below_margin = gate.min_margin() > 0 && d->path().steps_size() > 0 && d->min_margin() < gate.min_margin();
  const bool below_confidence = gate.min_confidence() > 0 && d->path_confidence() < gate.min_confidence();
  out->set_gated(below_margin || below_confidence);
  std::lock_guard<std::mutex> lock(state_->mu);
  if (e_->report.model_version().empty()) e_->report.set_model_version(d->model_version());
  v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_DECISION, out->step(),
                                         absl::StrCat("model ", d->model_version(), ", frame ", frame.frame_id(),
                                                      " (sequence ", frame.sequence(), "), ", d->path().steps_size(),
                                                      " nodes on the path, min margin ", d->min_margin()));
  ev.set_skill(d->skill());
  ev.set_decision_id(d->decision_id());
  state_->EmitLocked(std::move(ev));
  return absl::OkStatus();
}

std::string EpisodeRunner::CheckBeforeSending(const std::string& skill, v1::StepOutcome* out) {
  std::string reject;
  if (!e_->library_skills.count(skill)) {
    reject = absl::StrCat("skill '", skill, "' is not in the skill library of task '", e_->task, "'; not sent");
  } else {
    std::lock_guard<std::mutex> lock(state_->mu);
    const RobotSession* r = state_->sessions.FindRobot(e_->robot_id);
    if (r && !r->skills.count(skill))
      reject = absl::StrCat("skill '", skill, "' is not among the skills the controller of robot '", e_->robot_id,
                            "' registered; not sent");
  }
  const double age = out->frame_age_ms();
  if (reject.empty() && chooser_->checks_frame_age() && age > e_->max_frame_age_ms)
    reject = absl::StrCat("decision frame is ", static_cast<int64_t>(age), " ms old (limit ", e_->max_frame_age_ms,
                          " ms); not sent");
  return reject;
}

// Stored like a sent command, so an audit of the decision shows why nothing moved.
void EpisodeRunner::RecordRejection(const std::string& skill, const std::string& reject, v1::StepOutcome* out) {
  out->set_command_state(v1::COMMAND_STATE_REJECTED);
  out->set_reason(reject);
  auto c = CommandLedger::Draft(e_->robot_id, skill, out->decision_id(), e_->id, out->step());
  CommandLedger::Finalize(c.get(), v1::COMMAND_STATE_REJECTED, reject);
  *c->result.mutable_ended() = c->result.sent();
  StoreCommand(c->result);
  std::lock_guard<std::mutex> lock(state_->mu);
  v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_REJECTED, out->step(), reject);
  ev.set_skill(skill);
  ev.set_decision_id(out->decision_id());
  ev.set_command_state(v1::COMMAND_STATE_REJECTED);
  state_->EmitLocked(std::move(ev));
}

v1::CommandResult EpisodeRunner::Execute(const std::string& skill, const std::string& decision_id, int step,
                                         v1::DecisionTimings* timings) {
  std::unique_lock<std::mutex> lock(state_->mu);
  auto c = CommandLedger::Draft(e_->robot_id, skill, decision_id, e_->id, step);
  RobotSession* robot = state_->sessions.FindRobot(e_->robot_id);
  std::string stop = state_->StopReasonLocked(*e_, client_gone_);
  if (stop.empty() && !robot->command_id.empty())
    stop = absl::StrCat("command ", robot->command_id, " is still in flight");
  if (!stop.empty()) {
    CommandLedger::Finalize(c.get(), v1::COMMAND_STATE_REJECTED, absl::StrCat("not sent: ", stop));
    return state_->ledger.Insert(c)->result;
  }
  c->result.set_session_id(robot->session_id);
  c->result.set_sequence(robot->next_sequence++);
  c->result.set_state(v1::COMMAND_STATE_PENDING);
  state_->ledger.Insert(c);
  robot->command_id = c->result.command_id();
  const auto recording = std::chrono::steady_clock::now();
  const bool recorded = RecordAheadLocked(lock, c.get());
  timings->set_command_record_ms(util::MillisecondsSince(recording));
  if (!recorded) return c->result;
  c->result.set_state(v1::COMMAND_STATE_SENT);
  c->deadline = state_->Now() + std::chrono::milliseconds(e_->command_timeout_ms);
  v1::ControllerSessionResponse m;
  auto* sc = m.mutable_command();
  sc->set_command_id(c->result.command_id());
  sc->set_skill(skill);
  for (const auto& a : SkillArguments(skill)) sc->add_args(a);
  SetWallIn(sc->mutable_deadline(), e_->command_timeout_ms);
  sc->set_decision_id(decision_id);
  sc->set_episode_id(e_->id);
  sc->set_step(step);
  sc->set_sequence(c->result.sequence());
  robot->at_observation_pose = false;
  c->sent_at = std::chrono::steady_clock::now();
  if (!robot->link || !robot->link->Send(m, false)) {
    state_->FinalizeLocked(c.get(), v1::COMMAND_STATE_REJECTED, "controller stream closed; not sent");
    return c->result;
  }
  v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_COMMAND, step, absl::StrCat("sequence ", c->result.sequence()));
  ev.set_skill(skill);
  ev.set_command_id(c->result.command_id());
  ev.set_decision_id(decision_id);
  ev.set_command_state(v1::COMMAND_STATE_SENT);
  state_->EmitLocked(std::move(ev));
  state_->Log(LogFields({{"event", "command_sent"}, {"command_id", c->result.command_id()},
                         {"robot_id", e_->robot_id}, {"skill", skill}, {"sequence", c->result.sequence()},
                         {"episode_id", e_->id}, {"step", step}}));
  AwaitFinalLocked(lock, c.get(), robot);
  timings->set_command_ms(c->answered_ms);
  return c->result;
}

// The robot is reserved for `c` (its command_id) while the PENDING record is written without
// the lock; an e-stop or a lost session in that time finalizes `c` itself.
bool EpisodeRunner::RecordAheadLocked(std::unique_lock<std::mutex>& lock, CommandRecord* c) {
  const v1::CommandResult pending = c->result;
  lock.unlock();
  const absl::Status recorded = RecordAhead(pending);
  lock.lock();
  if (c->final()) return false;
  std::string stop;
  if (!recorded.ok()) {
    record_refused_ = true;
    stop = absl::StrCat("the store did not take the command's record (", recorded.message(),
                        "); nothing moves that is not recorded");
  } else {
    stop = state_->StopReasonLocked(*e_, client_gone_);
    if (stop.empty() && state_->sessions.FindRobot(e_->robot_id)->session_id != pending.session_id())
      stop = "the controller reconnected while the command was being recorded";
  }
  if (stop.empty()) return true;
  state_->FinalizeLocked(c, v1::COMMAND_STATE_REJECTED, absl::StrCat("not sent: ", stop));
  return false;
}

// E-stop and a lost controller finalize the command themselves; an abort or a deadline
// cancels it on the stream and waits cancel_grace_ms for the controller's answer.
void EpisodeRunner::AwaitFinalLocked(std::unique_lock<std::mutex>& lock, CommandRecord* c, RobotSession* robot) {
  GatewayClock::time_point give_up{};
  std::string cancel_why;
  bool timed_out = false;
  while (!c->final()) {
    const auto now = state_->Now();
    if (!c->cancel_sent) {
      std::string stop = state_->StopReasonLocked(*e_, client_gone_);
      if (stop.empty() && now >= c->deadline) {
        stop = absl::StrCat("deadline of ", e_->command_timeout_ms, " ms exceeded");
        timed_out = true;
      }
      if (!stop.empty()) {
        v1::ControllerSessionResponse cm;
        cm.mutable_cancel()->set_command_id(c->result.command_id());
        cm.mutable_cancel()->set_reason(stop);
        if (robot->link && robot->session_id == c->result.session_id()) robot->link->Send(cm, false);
        c->cancel_sent = true;
        cancel_why = stop;
        give_up = now + std::chrono::milliseconds(state_->options.cancel_grace_ms);
      }
    } else if (now >= give_up) {
      state_->FinalizeLocked(c, timed_out ? v1::COMMAND_STATE_REJECTED : v1::COMMAND_STATE_CANCELED,
                             absl::StrCat(cancel_why, "; the controller did not confirm the cancel within ",
                                          state_->options.cancel_grace_ms, " ms"));
      break;
    }
    const bool cancel_sent = c->cancel_sent;
    state_->WaitLocked(lock, cancel_sent ? give_up : c->deadline, [&] {
      return c->final() || (!cancel_sent && !state_->StopReasonLocked(*e_, client_gone_).empty());
    });
  }
}

void EpisodeRunner::AddStep(const v1::StepOutcome& out) {
  std::lock_guard<std::mutex> lock(state_->mu);
  *e_->report.add_steps() = out;
  state_->cv.notify_all();
}

int64_t EpisodeRunner::LatestSequence() {
  v1::GetLatestFrameRequest q;
  q.set_robot_id(e_->robot_id);
  q.set_camera_id(e_->camera);
  auto f = state_->peers.latest_frame(q);
  return f.ok() ? f->frame().sequence() : 0;
}

}  // namespace concepttree::services
