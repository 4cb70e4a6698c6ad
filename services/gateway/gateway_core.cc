#include "services/gateway/gateway_core.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/uuid.h"
#include "services/common/log_fields.h"
#include "services/common/timestamp.h"

namespace concepttree::services {
namespace {

using Clock = std::chrono::steady_clock;
using Json = nlohmann::json;

constexpr char kDefaultCamera[] = "side";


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

int64_t MsSince(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t).count();
}

using services::LogFields;
std::string Fields(const Json& j) { return LogFields(j); }

std::string StateWord(v1::CommandState s) {
  switch (s) {
    case v1::COMMAND_STATE_SENT: return "sent";
    case v1::COMMAND_STATE_ACCEPTED: return "accepted";
    case v1::COMMAND_STATE_EXECUTING: return "executing";
    case v1::COMMAND_STATE_SUCCEEDED: return "succeeded";
    case v1::COMMAND_STATE_ABORTED: return "aborted";
    case v1::COMMAND_STATE_CANCELED: return "canceled";
    case v1::COMMAND_STATE_REJECTED: return "rejected";
    default: return "unspecified";
  }
}

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t')) --b;
  return s.substr(a, b - a);
}

}  // namespace

std::vector<std::string> SkillArguments(const std::string& skill) {
  std::vector<std::string> args;
  const size_t open = skill.find('(');
  const size_t close = skill.rfind(')');
  if (open == std::string::npos || close == std::string::npos || close <= open) return args;
  const std::string inner = skill.substr(open + 1, close - open - 1);
  size_t start = 0;
  while (start <= inner.size()) {
    const size_t comma = inner.find(',', start);
    const std::string a = Trim(inner.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (!a.empty()) args.push_back(a);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return args;
}

bool IsFinalState(v1::CommandState s) {
  return s == v1::COMMAND_STATE_SUCCEEDED || s == v1::COMMAND_STATE_ABORTED || s == v1::COMMAND_STATE_CANCELED ||
         s == v1::COMMAND_STATE_REJECTED;
}

std::string ModeName(v1::EpisodeMode mode) {
  switch (mode) {
    case v1::EPISODE_MODE_EVALUATION: return "evaluation";
    case v1::EPISODE_MODE_SUPERVISED: return "supervised";
    case v1::EPISODE_MODE_RECORD: return "record";
    default: return "autonomous";
  }
}

struct GatewayCore::Robot {
  std::string robot_id;
  std::string session_id;  // empty while disconnected
  std::shared_ptr<ControllerLink> link;
  std::set<std::string> skills;
  std::vector<std::string> tasks;
  std::string description;
  int heartbeat_ms = 1000;  // the controller's promise
  Clock::time_point last_seen;
  std::string lost_reason;
  bool at_observation_pose = false;
  int64_t next_sequence = 1;  // per session
  std::string command_id;     // in flight
  std::string episode_id;     // running
  std::optional<v1::EpisodeReady> ready;
  bool estopped = false;
  std::string estop_reason;
};

struct GatewayCore::Command {
  v1::CommandResult result;
  Clock::time_point deadline;
  bool cancel_sent = false;
};

struct GatewayCore::Episode {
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

  // Guarded by mu_.
  v1::EpisodeReport report;
  bool running = true;
  bool paused = false;
  int step_tokens = 0;
  std::string abort_reason;
  // Supervised mode: the pending decision.
  bool awaiting = false;
  bool verdict_busy = false;  // an Override is being stored
  std::string pending_decision;
  std::string pending_skill;
  std::optional<std::string> verdict_skill;
  bool verdict_overridden = false;
  std::string verdict_note;
};

GatewayCore::GatewayCore(GatewayOptions options, GatewayPeers peers)
    : options_(std::move(options)), peers_(std::move(peers)) {
  ticker_ = std::thread([this] { Ticker(); });
}

GatewayCore::~GatewayCore() { Shutdown(); }

void GatewayCore::Log(const std::string& fields) const {
  if (options_.log) options_.log(fields);
}

void GatewayCore::Shutdown() {
  std::vector<std::shared_ptr<ControllerLink>> to_close;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!shutdown_) {
      shutdown_ = true;
      for (auto& [id, r] : robots_)
        if (!r->session_id.empty()) LoseSessionLocked(r.get(), "gateway shutting down", &to_close);
    }
  }
  cv_.notify_all();
  for (auto& l : to_close) l->Close(absl::UnavailableError("gateway shutting down"));
  if (ticker_.joinable() && ticker_.get_id() != std::this_thread::get_id()) ticker_.join();
}

// ---------------------------------------------------------------------------------------
// Sessions

GatewayCore::Robot* GatewayCore::FindRobotLocked(const std::string& robot_id) {
  auto it = robots_.find(robot_id);
  return it == robots_.end() ? nullptr : it->second.get();
}

bool GatewayCore::EStoppedLocked(const Robot& r) const { return global_estop_ || r.estopped; }

absl::StatusOr<std::string> GatewayCore::Register(const v1::RegisterController& reg,
                                                  std::shared_ptr<ControllerLink> link) {
  if (reg.robot_id().empty()) return absl::InvalidArgumentError("register.robot_id is required");
  if (reg.robot_id().size() > 128) return absl::InvalidArgumentError("register.robot_id is longer than 128 characters");
  if (reg.skills_size() == 0)
    return absl::InvalidArgumentError(
        absl::StrCat("register.skills is empty; robot '", reg.robot_id(), "' must name the skills it can execute"));
  for (const auto& s : reg.skills())
    if (s.empty()) return absl::InvalidArgumentError("register.skills has an empty skill name");
  if (reg.heartbeat_ms() < 0 || reg.heartbeat_ms() > 10000)
    return absl::InvalidArgumentError(
        absl::StrCat("register.heartbeat_ms must be in [0, 10000] (0 = 1000), got ", reg.heartbeat_ms()));
  std::string session;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (shutdown_) return absl::UnavailableError("gateway shutting down");
    auto& slot = robots_[reg.robot_id()];
    if (!slot) {
      slot = std::make_unique<Robot>();
      slot->robot_id = reg.robot_id();
    }
    Robot* r = slot.get();
    if (!r->session_id.empty()) {
      const int64_t lost_after = LostAfterMs(*r);
      return absl::AlreadyExistsError(absl::StrCat(
          "robot '", reg.robot_id(), "' already has a controller session (", r->session_id, ", last message ",
          MsSince(r->last_seen), " ms ago); one session per robot: stop the other controller, or wait until the "
          "gateway marks a silent one lost (after ", lost_after, " ms)"));
    }
    session = util::NewUuid();
    r->session_id = session;
    r->link = std::move(link);
    r->skills = std::set<std::string>(reg.skills().begin(), reg.skills().end());
    r->tasks.assign(reg.tasks().begin(), reg.tasks().end());
    r->description = reg.description();
    r->heartbeat_ms = reg.heartbeat_ms() > 0 ? reg.heartbeat_ms() : 1000;
    r->last_seen = Clock::now();
    r->lost_reason.clear();
    r->at_observation_pose = false;
    r->next_sequence = 1;
    r->command_id.clear();
    session_robot_[session] = r->robot_id;
    v1::GatewayMessage accepted;
    accepted.mutable_accepted()->set_session_id(session);
    accepted.mutable_accepted()->set_heartbeat_ms(options_.heartbeat_ms);
    accepted.mutable_accepted()->set_lost_after_ms(static_cast<int32_t>(LostAfterMs(*r)));
    r->link->Send(accepted, false);
    if (EStoppedLocked(*r)) {
      // A reconnecting robot learns at once that it must stay stopped.
      v1::GatewayMessage stop;
      stop.mutable_estop()->set_reason(
          absl::StrCat("e-stop latched at the gateway: ", r->estopped ? r->estop_reason : global_estop_reason_));
      r->link->Send(stop, true);
    }
    Log(Fields({{"event", "controller_registered"},
                {"robot_id", r->robot_id},
                {"session_id", session},
                {"skills", r->skills.size()},
                {"heartbeat_ms", r->heartbeat_ms},
                {"description", r->description}}));
  }
  cv_.notify_all();
  return session;
}

int64_t GatewayCore::LostAfterMs(const Robot& r) const {
  return std::max<int64_t>(int64_t{options_.lost_after_heartbeats} * r.heartbeat_ms, options_.min_lost_after_ms);
}

void GatewayCore::LoseSessionLocked(Robot* r, const std::string& why,
                                    std::vector<std::shared_ptr<ControllerLink>>* to_close) {
  if (!r->command_id.empty()) {
    auto it = commands_.find(r->command_id);
    if (it != commands_.end() && !IsFinalState(it->second->result.state()))
      FinalizeLocked(it->second.get(), v1::COMMAND_STATE_ABORTED, absl::StrCat("controller lost: ", why));
    r->command_id.clear();
  }
  Log(Fields({{"event", "session_ended"}, {"robot_id", r->robot_id}, {"session_id", r->session_id}, {"why", why}}));
  session_robot_.erase(r->session_id);
  r->session_id.clear();
  r->lost_reason = why;
  r->at_observation_pose = false;
  r->ready.reset();
  if (r->link) to_close->push_back(std::move(r->link));
  r->link.reset();
}

void GatewayCore::Disconnect(const std::string& session_id, const std::string& why) {
  std::vector<std::shared_ptr<ControllerLink>> to_close;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = session_robot_.find(session_id);
    if (it == session_robot_.end()) return;
    Robot* r = FindRobotLocked(it->second);
    if (r && r->session_id == session_id) LoseSessionLocked(r, why, &to_close);
  }
  cv_.notify_all();
  for (auto& l : to_close) l->Close(absl::OkStatus());
}

absl::Status GatewayCore::OnMessage(const std::string& session_id, const v1::ControllerMessage& m) {
  std::lock_guard<std::mutex> lock(mu_);
  auto sit = session_robot_.find(session_id);
  if (sit == session_robot_.end())
    return absl::FailedPreconditionError(
        absl::StrCat("session ", session_id, " is no longer active (lost or closed); reconnect and register again"));
  Robot* r = FindRobotLocked(sit->second);
  r->last_seen = Clock::now();
  switch (m.kind_case()) {
    case v1::ControllerMessage::kRegister:
      return absl::InvalidArgumentError("register may only be the first message of a session");
    case v1::ControllerMessage::kHeartbeat:
      r->at_observation_pose = m.heartbeat().at_observation_pose();
      break;
    case v1::ControllerMessage::kReady: {
      const auto& rd = m.ready();
      if (rd.episode_id().empty() || rd.episode_id() != r->episode_id) {
        Log(Fields({{"event", "stale_ready"}, {"robot_id", r->robot_id}, {"episode_id", rd.episode_id()}}));
        break;
      }
      r->ready = rd;
      r->at_observation_pose = rd.at_observation_pose();
      break;
    }
    case v1::ControllerMessage::kUpdate: {
      const auto& u = m.update();
      auto it = commands_.find(u.command_id());
      if (it == commands_.end()) {
        Log(Fields({{"event", "update_unknown_command"}, {"robot_id", r->robot_id}, {"command_id", u.command_id()}}));
        break;
      }
      Command* c = it->second.get();
      if (c->result.session_id() != session_id) {
        Log(Fields({{"event", "update_other_session"}, {"robot_id", r->robot_id}, {"command_id", u.command_id()}}));
        break;
      }
      if (IsFinalState(c->result.state())) break;  // final states never change; late updates are ignored
      const v1::CommandState now = c->result.state();
      switch (u.state()) {
        case v1::COMMAND_STATE_ACCEPTED:
          if (now == v1::COMMAND_STATE_SENT) c->result.set_state(v1::COMMAND_STATE_ACCEPTED);
          break;
        case v1::COMMAND_STATE_EXECUTING:
          c->result.set_state(v1::COMMAND_STATE_EXECUTING);
          c->result.set_progress(std::clamp(u.progress(), 0.0, 1.0));
          break;
        case v1::COMMAND_STATE_SUCCEEDED:
        case v1::COMMAND_STATE_ABORTED:
        case v1::COMMAND_STATE_CANCELED:
          if (u.state() == v1::COMMAND_STATE_SUCCEEDED) {
            c->result.set_progress(1.0);
            c->result.set_task_complete(u.task_complete());
          }
          c->result.set_at_observation_pose(u.at_observation_pose());
          c->result.set_observation_sequence(u.observation_sequence());
          r->at_observation_pose = u.at_observation_pose();
          FinalizeLocked(c, u.state(), u.reason());
          break;
        default:
          return absl::InvalidArgumentError(absl::StrCat("command ", u.command_id(), ": a controller may not report ",
                                                         v1::CommandState_Name(u.state())));
      }
      if (!IsFinalState(c->result.state())) {
        auto it_e = episodes_.find(c->result.episode_id());
        if (it_e != episodes_.end()) {
          v1::EpisodeEvent ev = EventFor(*it_e->second, "command_update", c->result.step(), u.reason());
          ev.set_skill(c->result.skill());
          ev.set_command_id(c->result.command_id());
          ev.set_command_state(c->result.state());
          ev.set_progress(c->result.progress());
          EmitLocked(std::move(ev));
        }
      }
      break;
    }
    default:
      return absl::InvalidArgumentError("empty ControllerMessage (set register, update, heartbeat or ready)");
  }
  cv_.notify_all();
  return absl::OkStatus();
}

void GatewayCore::Ticker() {
  auto next_beat = Clock::now();
  std::unique_lock<std::mutex> lock(mu_);
  while (!shutdown_) {
    cv_.wait_for(lock, std::chrono::milliseconds(std::min(50, std::max(5, options_.heartbeat_ms / 4))));
    if (shutdown_) break;
    std::vector<std::shared_ptr<ControllerLink>> to_close;
    std::vector<std::string> lost_why;
    const auto now = Clock::now();
    for (auto& [id, r] : robots_) {
      if (r->session_id.empty()) continue;
      const int64_t lost_after = LostAfterMs(*r);
      const int64_t silent = MsSince(r->last_seen);
      if (silent > lost_after) {
        const size_t before = to_close.size();
        LoseSessionLocked(r.get(), absl::StrCat("no message for ", silent, " ms (heartbeat ", r->heartbeat_ms,
                                                " ms, lost after ", lost_after, " ms)"),
                          &to_close);
        if (to_close.size() > before) lost_why.push_back(r->lost_reason);
      }
    }
    if (now >= next_beat) {
      next_beat = now + std::chrono::milliseconds(options_.heartbeat_ms);
      v1::GatewayMessage hb;
      *hb.mutable_heartbeat()->mutable_time() = NowTimestamp();
      for (auto& [id, r] : robots_)
        if (!r->session_id.empty() && r->link) r->link->Send(hb, false);
    }
    if (!to_close.empty()) {
      lock.unlock();
      cv_.notify_all();
      for (size_t i = 0; i < to_close.size(); ++i)
        to_close[i]->Close(absl::UnavailableError(
            absl::StrCat("session marked lost: ", i < lost_why.size() ? lost_why[i] : "silent")));
      lock.lock();
    }
  }
}

// ---------------------------------------------------------------------------------------
// Commands

GatewayCore::Command* GatewayCore::InsertCommandLocked(std::unique_ptr<Command> c) {
  const std::string id = c->result.command_id();
  Command* p = c.get();
  commands_[id] = std::move(c);
  command_order_.push_back(id);
  while (commands_.size() > options_.max_results && !command_order_.empty()) {
    auto it = commands_.find(command_order_.front());
    if (it != commands_.end() && !IsFinalState(it->second->result.state())) break;
    if (it != commands_.end()) commands_.erase(it);
    command_order_.pop_front();
  }
  return p;
}

void GatewayCore::FinalizeLocked(Command* c, v1::CommandState state, const std::string& reason) {
  if (IsFinalState(c->result.state())) return;
  c->result.set_state(state);
  c->result.set_reason(reason);
  *c->result.mutable_ended() = NowTimestamp();
  Robot* r = FindRobotLocked(c->result.robot_id());
  if (r && r->command_id == c->result.command_id()) r->command_id.clear();
  Log(Fields({{"event", "command_final"},
              {"command_id", c->result.command_id()},
              {"robot_id", c->result.robot_id()},
              {"skill", c->result.skill()},
              {"state", StateWord(state)},
              {"reason", reason},
              {"episode_id", c->result.episode_id()},
              {"step", c->result.step()}}));
  auto it = episodes_.find(c->result.episode_id());
  if (it != episodes_.end()) {
    v1::EpisodeEvent ev = EventFor(*it->second, "command_update", c->result.step(), reason);
    ev.set_skill(c->result.skill());
    ev.set_command_id(c->result.command_id());
    ev.set_command_state(state);
    ev.set_progress(c->result.progress());
    ev.set_decision_id(c->result.decision_id());
    EmitLocked(std::move(ev));
  }
  cv_.notify_all();
}

absl::StatusOr<v1::CommandResult> GatewayCore::GetResult(const std::string& command_id) const {
  if (command_id.empty()) return absl::InvalidArgumentError("command_id is required");
  std::lock_guard<std::mutex> lock(mu_);
  auto it = commands_.find(command_id);
  if (it == commands_.end())
    return absl::NotFoundError(absl::StrCat("command ", command_id,
                                            " is unknown to this gateway (never issued, or evicted after ",
                                            options_.max_results, " newer results)"));
  return it->second->result;
}

std::vector<v1::RobotInfo> GatewayCore::ListRobots() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<v1::RobotInfo> out;
  for (const auto& [id, r] : robots_) {
    v1::RobotInfo info;
    info.set_robot_id(id);
    for (const auto& s : r->skills) info.add_skills(s);
    info.set_connected(!r->session_id.empty());
    info.set_estopped(EStoppedLocked(*r));
    info.set_estop_reason(r->estopped ? r->estop_reason : (global_estop_ ? global_estop_reason_ : ""));
    info.set_at_observation_pose(r->at_observation_pose);
    info.set_session_id(r->session_id);
    info.set_description(r->description);
    info.set_episode_id(r->episode_id);
    info.set_last_seen_ms_ago(MsSince(r->last_seen));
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
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<Robot*> targets;
    if (robot_id.empty()) {
      global_estop_ = true;
      global_estop_reason_ = reason;
      for (auto& [id, r] : robots_) targets.push_back(r.get());
    } else {
      auto& slot = robots_[robot_id];
      if (!slot) {
        slot = std::make_unique<Robot>();  // latched before it ever connects
        slot->robot_id = robot_id;
        slot->last_seen = Clock::now();
      }
      targets.push_back(slot.get());
    }
    v1::GatewayMessage stop;
    stop.mutable_estop()->set_reason(reason);
    for (Robot* r : targets) {
      if (!robot_id.empty()) {
        r->estopped = true;
        r->estop_reason = reason;
      }
      if (r->link && !r->session_id.empty()) r->link->Send(stop, /*urgent=*/true);
      if (!r->command_id.empty()) {
        auto it = commands_.find(r->command_id);
        if (it != commands_.end() && !IsFinalState(it->second->result.state())) {
          FinalizeLocked(it->second.get(), v1::COMMAND_STATE_CANCELED, absl::StrCat("e-stop: ", reason));
          ++canceled;
        }
      }
      r->at_observation_pose = false;  // the arm stops where it is
      if (!r->episode_id.empty()) {
        auto it = episodes_.find(r->episode_id);
        if (it != episodes_.end()) EmitLocked(EventFor(*it->second, "estop", -1, reason));
      }
    }
    Log(Fields({{"event", "estop"}, {"robot_id", robot_id.empty() ? "*" : robot_id}, {"reason", reason},
                {"canceled", canceled}}));
  }
  cv_.notify_all();
  return canceled;
}

absl::Status GatewayCore::ResetEStop(const std::string& robot_id, const std::string& operator_id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (robot_id.empty()) {
      global_estop_ = false;
      global_estop_reason_.clear();
      for (auto& [id, r] : robots_) {
        r->estopped = false;
        r->estop_reason.clear();
      }
    } else {
      if (global_estop_)
        return absl::FailedPreconditionError(absl::StrCat(
            "a global e-stop is latched (", global_estop_reason_, "); reset it with an empty robot_id"));
      Robot* r = FindRobotLocked(robot_id);
      if (!r) return absl::NotFoundError(absl::StrCat("robot '", robot_id, "' is unknown to the gateway"));
      r->estopped = false;
      r->estop_reason.clear();
    }
    Log(Fields({{"event", "estop_reset"}, {"robot_id", robot_id.empty() ? "*" : robot_id}, {"operator_id", operator_id}}));
  }
  cv_.notify_all();
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------
// Events

v1::EpisodeEvent GatewayCore::EventFor(const Episode& e, const std::string& kind, int step,
                                       const std::string& detail) const {
  v1::EpisodeEvent ev;
  ev.set_episode_id(e.id);
  ev.set_robot_id(e.robot_id);
  ev.set_kind(kind);
  ev.set_step(step);
  ev.set_detail(detail);
  return ev;
}

void GatewayCore::EmitLocked(v1::EpisodeEvent ev) {
  ev.set_event_sequence(next_event_++);
  *ev.mutable_time() = NowTimestamp();
  events_.push_back(std::move(ev));
  while (events_.size() > options_.max_events) events_.pop_front();
  cv_.notify_all();
}

absl::Status GatewayCore::Watch(const v1::WatchEpisodeRequest& req,
                                const std::function<bool(const v1::EpisodeEvent&)>& on_event,
                                const std::function<bool()>& client_gone) {
  const std::string& filter = req.episode_id();
  int64_t cursor = req.after_sequence();
  if (!filter.empty()) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!episodes_.count(filter))
      return absl::NotFoundError(absl::StrCat("episode '", filter, "' is unknown to the gateway"));
  } else if (cursor == 0) {
    std::lock_guard<std::mutex> lock(mu_);
    cursor = next_event_ - 1;  // watching everything: from now on
  }
  while (true) {
    std::vector<v1::EpisodeEvent> batch;
    bool episode_done = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait_for(lock, std::chrono::milliseconds(200),
                   [&] { return shutdown_ || next_event_ - 1 > cursor; });
      if (shutdown_) return absl::UnavailableError("gateway shutting down");
      if (!events_.empty()) {
        const int64_t first = events_.front().event_sequence();
        for (size_t i = static_cast<size_t>(std::max<int64_t>(0, cursor + 1 - first)); i < events_.size(); ++i) {
          const auto& ev = events_[i];
          if (filter.empty() || ev.episode_id() == filter) batch.push_back(ev);
        }
        cursor = std::max(cursor, events_.back().event_sequence());
      }
      if (!filter.empty()) {
        auto it = episodes_.find(filter);
        episode_done = it == episodes_.end() || !it->second->running;
      }
    }
    for (const auto& ev : batch) {
      if (!on_event(ev)) return absl::OkStatus();
      if (!filter.empty() && ev.kind() == "ended") return absl::OkStatus();
    }
    if (episode_done) return absl::OkStatus();  // its "ended" event was already delivered or evicted
    if (client_gone && client_gone()) return absl::OkStatus();
  }
}

// ---------------------------------------------------------------------------------------
// Episodes

std::string GatewayCore::StopReasonLocked(const Episode& e, const std::function<bool()>& client_gone) const {
  if (shutdown_) return "gateway shutting down";
  if (!e.abort_reason.empty()) return absl::StrCat("aborted: ", e.abort_reason);
  auto it = robots_.find(e.robot_id);
  if (it == robots_.end()) return absl::StrCat("robot '", e.robot_id, "' is unknown");
  const Robot& r = *it->second;
  if (EStoppedLocked(r)) return absl::StrCat("e-stop: ", r.estopped ? r.estop_reason : global_estop_reason_);
  if (r.session_id.empty()) return absl::StrCat("controller of robot '", e.robot_id, "' lost: ", r.lost_reason);
  if (r.session_id != e.session_id)
    return absl::StrCat("controller of robot '", e.robot_id, "' reconnected during the episode (new session)");
  if (client_gone && client_gone()) return "the RunEpisode caller went away (canceled or deadline exceeded)";
  return "";
}

absl::StatusOr<v1::EpisodeReport> GatewayCore::RunEpisode(const v1::RunEpisodeRequest& req,
                                                          const std::function<bool()>& client_gone) {
  if (req.task().empty()) return absl::InvalidArgumentError("task is required");
  if (req.robot_id().empty()) return absl::InvalidArgumentError("robot_id is required");
  if (!v1::EpisodeMode_IsValid(req.mode()))
    return absl::InvalidArgumentError(absl::StrCat("mode has unknown value ", req.mode()));
  if (req.max_steps() < 0 || req.max_frame_age_ms() < 0 || req.command_timeout_ms() < 0 ||
      req.approval_timeout_ms() < 0)
    return absl::InvalidArgumentError("max_steps and the *_ms limits must be >= 0 (0 = default)");
  auto e = std::make_shared<Episode>();
  e->request = req;
  e->mode = req.mode() == v1::EPISODE_MODE_UNSPECIFIED ? v1::EPISODE_MODE_AUTONOMOUS : req.mode();
  e->id = req.episode_id().empty() ? util::NewUuid() : req.episode_id();
  e->task = req.task();
  e->robot_id = req.robot_id();
  e->camera = req.camera_id().empty() ? kDefaultCamera : req.camera_id();
  e->max_frame_age_ms = req.max_frame_age_ms() > 0 ? req.max_frame_age_ms() : options_.default_max_frame_age_ms;
  e->command_timeout_ms =
      req.command_timeout_ms() > 0 ? req.command_timeout_ms() : options_.default_command_timeout_ms;
  e->approval_timeout_ms =
      req.approval_timeout_ms() > 0 ? req.approval_timeout_ms() : options_.default_approval_timeout_ms;
  const bool scripted = e->mode == v1::EPISODE_MODE_EVALUATION || e->mode == v1::EPISODE_MODE_RECORD;

  auto lib = peers_.get_skill_library(req.task());
  if (!lib.ok())
    return absl::FailedPreconditionError(
        absl::StrCat("cannot run an episode of task '", req.task(), "' without its skill library: ", lib.status().message()));
  e->library = *lib;
  for (const auto& s : lib->skills()) e->library_skills.insert(s.name());
  if (e->library_skills.empty())
    return absl::FailedPreconditionError(absl::StrCat("the skill library of task '", req.task(), "' is empty"));
  const int expert = lib->expert_sequence_size();
  if (scripted && expert == 0)
    return absl::FailedPreconditionError(absl::StrCat("task '", req.task(), "' has no expert sequence; ",
                                                      ModeName(e->mode), " mode executes it"));
  for (const auto& s : lib->expert_sequence())
    if (!e->library_skills.count(s))
      return absl::FailedPreconditionError(absl::StrCat("the expert sequence of task '", req.task(), "' names '", s,
                                                        "', which is not in its skill library"));
  e->max_steps = req.max_steps() > 0 ? req.max_steps() : (scripted ? expert : std::max(2 * expert, 1));
  if (scripted) e->max_steps = std::min(e->max_steps, expert);

  {
    std::lock_guard<std::mutex> lock(mu_);
    if (shutdown_) return absl::UnavailableError("gateway shutting down");
    Robot* r = FindRobotLocked(req.robot_id());
    if (!r || r->session_id.empty()) {
      std::vector<std::string> connected;
      for (const auto& [id, rr] : robots_)
        if (!rr->session_id.empty()) connected.push_back(id);
      return absl::FailedPreconditionError(absl::StrCat(
          "robot '", req.robot_id(), "' has no controller session; start its controller first (connected: ",
          connected.empty() ? "none" : absl::StrJoin(connected, ", "), ")"));
    }
    if (EStoppedLocked(*r))
      return absl::FailedPreconditionError(absl::StrCat("the e-stop of robot '", req.robot_id(), "' is latched (",
                                                        r->estopped ? r->estop_reason : global_estop_reason_,
                                                        "); ResetEStop first"));
    if (!r->episode_id.empty())
      return absl::FailedPreconditionError(absl::StrCat("robot '", req.robot_id(), "' is running episode ",
                                                        r->episode_id, "; one episode per robot at a time"));
    if (!r->tasks.empty() && std::find(r->tasks.begin(), r->tasks.end(), req.task()) == r->tasks.end())
      return absl::FailedPreconditionError(absl::StrCat("the controller of robot '", req.robot_id(),
                                                        "' runs task(s) ", absl::StrJoin(r->tasks, ", "), ", not '",
                                                        req.task(), "'"));
    if (scripted)
      for (const auto& s : lib->expert_sequence())
        if (!r->skills.count(s))
          return absl::FailedPreconditionError(absl::StrCat("the controller of robot '", req.robot_id(),
                                                            "' did not register skill '", s,
                                                            "' of the expert sequence"));
    if (episodes_.count(e->id))
      return absl::AlreadyExistsError(absl::StrCat("episode ", e->id, " already exists; episode ids are unique"));
    e->session_id = r->session_id;
    r->episode_id = e->id;
    r->ready.reset();
    e->report.set_episode_id(e->id);
    e->report.set_task(e->task);
    e->report.set_mode(e->mode);
    e->report.set_robot_id(e->robot_id);
    e->report.set_running(true);
    e->report.set_expert_steps(expert);
    episodes_[e->id] = e;
    episode_order_.push_back(e->id);
    while (episode_order_.size() > options_.max_reports) {
      auto it = episodes_.find(episode_order_.front());
      if (it != episodes_.end() && it->second->running) break;
      if (it != episodes_.end()) episodes_.erase(it);
      episode_order_.pop_front();
    }
  }

  // The store's episode row: decisions and frames of the episode refer to it.
  v1::Episode se;
  se.set_episode_id(e->id);
  se.set_task(e->task);
  se.set_split(req.split().empty() ? ModeName(e->mode) : req.split());
  se.set_seed(req.seed());
  se.set_robot_id(e->robot_id);
  se.set_provenance(absl::StrCat("gateway ", ModeName(e->mode), " episode"));
  if (scripted)  // the executed skills are known in advance: the expert sequence
    for (int i = 0; i < e->max_steps; ++i) {
      auto* st = se.add_steps();
      st->set_index(i);
      st->set_skill(lib->expert_sequence(i));
      st->set_num_frames(50);
    }
  auto created = peers_.create_episode(se);
  if (!created.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    Robot* r = FindRobotLocked(e->robot_id);
    if (r && r->episode_id == e->id) r->episode_id.clear();
    episodes_.erase(e->id);
    return absl::Status(created.status().code(),
                        absl::StrCat("cannot record episode ", e->id, ": ", created.status().message()));
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    EmitLocked(EventFor(*e, "started", -1,
                        absl::StrCat(ModeName(e->mode), " episode of ", e->task, " on ", e->robot_id, ", at most ",
                                     e->max_steps, " steps")));
  }
  Log(Fields({{"event", "episode_started"}, {"episode_id", e->id}, {"task", e->task}, {"robot_id", e->robot_id},
              {"mode", ModeName(e->mode)}, {"max_steps", e->max_steps}}));

  std::string end_reason;
  const absl::Status s = RunSteps(e.get(), client_gone, &end_reason);
  if (!s.ok() && end_reason.empty()) end_reason = std::string(s.message());
  EndEpisode(e.get(), end_reason);
  StoreReport(e.get());
  std::lock_guard<std::mutex> lock(mu_);
  return e->report;
}

absl::StatusOr<v1::EpisodeReady> GatewayCore::BeginOnController(Episode* e, const std::function<bool()>& client_gone) {
  std::unique_lock<std::mutex> lock(mu_);
  Robot* r = FindRobotLocked(e->robot_id);
  std::string stop = StopReasonLocked(*e, client_gone);
  if (!stop.empty()) return absl::FailedPreconditionError(stop);
  v1::GatewayMessage m;
  auto* b = m.mutable_begin_episode();
  b->set_episode_id(e->id);
  b->set_task(e->task);
  b->set_seed(e->request.seed());
  b->set_mode(e->mode);
  if (!r->link->Send(m, false)) return absl::UnavailableError("controller stream closed");
  const auto deadline = Clock::now() + std::chrono::milliseconds(options_.observation_timeout_ms);
  while (!(r->ready && r->ready->episode_id() == e->id)) {
    stop = StopReasonLocked(*e, client_gone);
    if (!stop.empty()) return absl::FailedPreconditionError(stop);
    if (Clock::now() >= deadline)
      return absl::DeadlineExceededError(absl::StrCat("the controller of robot '", e->robot_id,
                                                      "' did not confirm the episode start (EpisodeReady) within ",
                                                      options_.observation_timeout_ms, " ms"));
    cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
  return *r->ready;
}

absl::Status GatewayCore::WaitObservationPose(Episode* e, const std::function<bool()>& client_gone) {
  std::unique_lock<std::mutex> lock(mu_);
  const auto deadline = Clock::now() + std::chrono::milliseconds(options_.observation_timeout_ms);
  while (true) {
    const std::string stop = StopReasonLocked(*e, client_gone);
    if (!stop.empty()) return absl::FailedPreconditionError(stop);
    Robot* r = FindRobotLocked(e->robot_id);
    if (r->at_observation_pose) return absl::OkStatus();
    if (Clock::now() >= deadline)
      return absl::DeadlineExceededError(absl::StrCat("the arm of robot '", e->robot_id,
                                                      "' is not at the observation pose after ",
                                                      options_.observation_timeout_ms, " ms"));
    cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

int64_t GatewayCore::LatestSequence(const Episode& e) {
  v1::GetLatestFrameRequest q;
  q.set_robot_id(e.robot_id);
  q.set_camera_id(e.camera);
  auto f = peers_.latest_frame(q);
  return f.ok() ? f->sequence() : 0;
}

absl::StatusOr<v1::Frame> GatewayCore::FetchFrame(Episode* e, const std::function<bool()>& client_gone) {
  v1::GetLatestFrameRequest q;
  q.set_robot_id(e->robot_id);
  q.set_camera_id(e->camera);
  q.set_max_age_ms(e->max_frame_age_ms);
  q.set_min_sequence(e->min_sequence);
  const auto start = Clock::now();
  const auto deadline = start + std::chrono::milliseconds(options_.frame_wait_ms);
  absl::Status last = absl::DeadlineExceededError("no answer");
  std::optional<v1::Frame> unstored;
  std::optional<Clock::time_point> first_fresh;  // when an acceptable frame first showed up
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      const std::string stop = StopReasonLocked(*e, client_gone);
      if (!stop.empty()) return absl::FailedPreconditionError(stop);
    }
    auto f = peers_.latest_frame(q);
    if (f.ok()) {
      // Prefer a stored frame so that the decision links to it, but do not let a slow store
      // age the decision: wait at most stored_frame_wait_ms after a fresh frame appeared.
      if (!first_fresh) first_fresh = Clock::now();
      if (f->frame_id() > 0 || Clock::now() - *first_fresh > std::chrono::milliseconds(options_.stored_frame_wait_ms))
        return *f;
      unstored = *f;
    } else {
      const auto code = f.status().code();
      if (code != absl::StatusCode::kNotFound && code != absl::StatusCode::kUnavailable &&
          code != absl::StatusCode::kFailedPrecondition && code != absl::StatusCode::kDeadlineExceeded)
        return f.status();
      last = f.status();
    }
    if (Clock::now() >= deadline) {
      if (unstored) return *unstored;
      return absl::UnavailableError(absl::StrCat("no fresh frame from ", e->robot_id, "/", e->camera,
                                                 " (sequence >= ", e->min_sequence, ", at most ", e->max_frame_age_ms,
                                                 " ms old) within ", options_.frame_wait_ms, " ms: ", last.message()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
  }
}

absl::StatusOr<std::string> GatewayCore::AwaitVerdict(Episode* e, v1::StepOutcome* out,
                                                      const std::function<bool()>& client_gone) {
  std::unique_lock<std::mutex> lock(mu_);
  e->awaiting = true;
  e->verdict_busy = false;
  e->pending_decision = out->decision_id();
  e->pending_skill = out->predicted_skill();
  e->verdict_skill.reset();
  e->verdict_overridden = false;
  {
    v1::EpisodeEvent ev = EventFor(*e, "awaiting_approval", out->step(),
                                   absl::StrCat("predicted '", out->predicted_skill(), "'; Approve, Override or Step"));
    ev.set_skill(out->predicted_skill());
    ev.set_decision_id(out->decision_id());
    EmitLocked(std::move(ev));
  }
  const auto deadline = Clock::now() + std::chrono::milliseconds(e->approval_timeout_ms);
  while (!e->verdict_skill) {
    const std::string stop = StopReasonLocked(*e, client_gone);
    if (!stop.empty() && !e->verdict_busy) {
      e->awaiting = false;
      return absl::FailedPreconditionError(stop);
    }
    if (Clock::now() >= deadline && !e->verdict_busy) {
      e->awaiting = false;
      return absl::DeadlineExceededError(
          absl::StrCat("no approval or override within ", e->approval_timeout_ms, " ms"));
    }
    cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
  e->awaiting = false;
  out->set_overridden(e->verdict_overridden);
  if (!e->verdict_note.empty()) out->set_reason(e->verdict_note);
  return *e->verdict_skill;
}

absl::Status GatewayCore::RunSteps(Episode* e, const std::function<bool()>& client_gone, std::string* end) {
  auto ready = BeginOnController(e, client_gone);
  if (!ready.ok()) {
    *end = std::string(ready.status().message());
    return absl::OkStatus();
  }
  if (!ready->ok()) {
    *end = absl::StrCat("the controller refused the episode: ", ready->reason());
    return absl::OkStatus();
  }
  e->min_sequence = ready->observation_sequence() > 0 ? ready->observation_sequence() : LatestSequence(*e) + 1;
  if (e->mode != v1::EPISODE_MODE_RECORD) {
    // Warm-up: a dry run (not stored, no episode history) makes the concept and policy
    // services load the active model now, so that loading it does not age the first
    // decision frame past max_frame_age_ms. Errors surface with the first real decision.
    v1::GetLatestFrameRequest q;
    q.set_robot_id(e->robot_id);
    q.set_camera_id(e->camera);
    if (auto f = peers_.latest_frame(q); f.ok()) {
      v1::PredictRequest p;
      p.set_task(e->task);
      *p.mutable_frame() = *f;
      p.mutable_frame()->set_frame_id(0);
      p.set_robot_id(e->robot_id);
      p.set_dry_run(true);
      (void)peers_.predict(p);
    }
  }
  const auto& expert = e->library.expert_sequence();
  const int T = expert.size();

  for (int step = 0; step < e->max_steps; ++step) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      while (true) {
        const std::string stop = StopReasonLocked(*e, client_gone);
        if (!stop.empty()) {
          *end = stop;
          return absl::OkStatus();
        }
        if (!e->paused) break;
        if (e->step_tokens > 0) {
          --e->step_tokens;
          break;
        }
        cv_.wait_for(lock, std::chrono::milliseconds(100));
      }
    }
    v1::StepOutcome out;
    out.set_step(step);
    const std::string expected = step < T ? expert[step] : "";
    const bool scripted = e->mode == v1::EPISODE_MODE_EVALUATION || e->mode == v1::EPISODE_MODE_RECORD;
    if (scripted) out.set_expected_skill(expected);
    auto record_and_end = [&](const std::string& why) {
      std::lock_guard<std::mutex> lock(mu_);
      *e->report.add_steps() = out;
      *end = why;
      cv_.notify_all();
    };

    // 1. The arm at the observation pose; 2. a frame captured after the last command.
    if (absl::Status s = WaitObservationPose(e, client_gone); !s.ok()) {
      *end = std::string(s.message());
      return absl::OkStatus();
    }
    auto frame = FetchFrame(e, client_gone);
    if (!frame.ok()) {
      *end = absl::StrCat("step ", step, ": ", frame.status().message());
      return absl::OkStatus();
    }
    out.set_frame_id(frame->frame_id());
    out.set_frame_sequence(frame->sequence());

    // 3. The decision.
    if (e->mode != v1::EPISODE_MODE_RECORD) {
      v1::PredictRequest p;
      p.set_task(e->task);
      *p.mutable_frame() = *frame;
      p.set_episode_id(e->id);
      p.set_robot_id(e->robot_id);
      p.set_step(step);
      if (e->mode == v1::EPISODE_MODE_EVALUATION) p.set_expected_skill(expected);
      auto d = peers_.predict(p);
      if (!d.ok()) {
        *end = absl::StrCat("step ", step, ": policy decision failed: ", d.status().message());
        return absl::OkStatus();
      }
      out.set_decision_id(d->decision_id());
      out.set_predicted_skill(d->skill());
      std::lock_guard<std::mutex> lock(mu_);
      if (e->report.model_version().empty()) e->report.set_model_version(d->model_version());
      v1::EpisodeEvent ev = EventFor(*e, "decision", step,
                                     absl::StrCat("model ", d->model_version(), ", frame ", frame->frame_id(),
                                                  " (sequence ", frame->sequence(), "), ", d->path().steps_size(),
                                                  " nodes on the path, min margin ", d->min_margin()));
      ev.set_skill(d->skill());
      ev.set_decision_id(d->decision_id());
      EmitLocked(std::move(ev));
    }

    // 4. The skill to execute.
    std::string skill;
    switch (e->mode) {
      case v1::EPISODE_MODE_EVALUATION: {
        const bool correct = out.predicted_skill() == expected;
        out.set_correct(correct);
        std::lock_guard<std::mutex> lock(mu_);
        if (correct && e->report.correct_prefix() == step) e->report.set_correct_prefix(step + 1);
        if (!correct) {
          e->report.set_mistakes(e->report.mistakes() + 1);
          v1::EpisodeEvent ev = EventFor(*e, "mismatch", step,
                                         absl::StrCat("predicted '", out.predicted_skill(), "', expected '", expected,
                                                      "'; recorded, executing the expected skill"));
          ev.set_skill(expected);
          ev.set_decision_id(out.decision_id());
          EmitLocked(std::move(ev));
        }
        skill = expected;
        break;
      }
      case v1::EPISODE_MODE_SUPERVISED: {
        auto v = AwaitVerdict(e, &out, client_gone);
        if (!v.ok()) {
          record_and_end(absl::StrCat("step ", step, ": ", v.status().message()));
          return absl::OkStatus();
        }
        skill = *v;
        break;
      }
      case v1::EPISODE_MODE_RECORD:
        skill = expected;
        break;
      default:
        skill = out.predicted_skill();
    }
    out.set_executed_skill(skill);

    // 5. Checks before anything moves.
    std::string reject;
    if (!e->library_skills.count(skill)) {
      reject = absl::StrCat("skill '", skill, "' is not in the skill library of task '", e->task, "'; not sent");
    } else {
      std::lock_guard<std::mutex> lock(mu_);
      Robot* r = FindRobotLocked(e->robot_id);
      if (r && !r->skills.count(skill))
        reject = absl::StrCat("skill '", skill, "' is not among the skills the controller of robot '", e->robot_id,
                              "' registered; not sent");
    }
    const double age = AgeMs(frame->receive_time().seconds() ? frame->receive_time() : frame->capture_time());
    out.set_frame_age_ms(age);
    // Supervised: the operator's verdict re-validates the scene (nothing moved meanwhile).
    if (reject.empty() && e->mode != v1::EPISODE_MODE_SUPERVISED && e->mode != v1::EPISODE_MODE_RECORD &&
        age > e->max_frame_age_ms)
      reject = absl::StrCat("decision frame is ", static_cast<int64_t>(age), " ms old (limit ", e->max_frame_age_ms,
                            " ms); not sent");
    if (!reject.empty()) {
      out.set_command_state(v1::COMMAND_STATE_REJECTED);
      out.set_reason(reject);
      {
        // Stored like a sent command, so an audit of the decision shows why nothing moved.
        v1::CommandResult c;
        c.set_command_id(util::NewUuid());
        c.set_robot_id(e->robot_id);
        c.set_skill(skill);
        c.set_decision_id(out.decision_id());
        c.set_episode_id(e->id);
        c.set_step(step);
        c.set_state(v1::COMMAND_STATE_REJECTED);
        c.set_reason(reject);
        *c.mutable_sent() = NowTimestamp();
        *c.mutable_ended() = c.sent();
        StoreCommand(e, c);
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        v1::EpisodeEvent ev = EventFor(*e, "rejected", step, reject);
        ev.set_skill(skill);
        ev.set_decision_id(out.decision_id());
        ev.set_command_state(v1::COMMAND_STATE_REJECTED);
        EmitLocked(std::move(ev));
      }
      record_and_end(absl::StrCat("step ", step, ": ", reject));
      return absl::OkStatus();
    }

    // 6. The command and its outcome.
    const v1::CommandResult res = Execute(e, skill, out.decision_id(), step, client_gone);
    StoreCommand(e, res);
    out.set_command_id(res.command_id());
    out.set_command_state(res.state());
    if (!res.reason().empty()) out.set_reason(res.reason());
    out.set_task_complete(res.task_complete());
    {
      std::lock_guard<std::mutex> lock(mu_);
      *e->report.add_steps() = out;
      cv_.notify_all();
    }
    if (res.state() != v1::COMMAND_STATE_SUCCEEDED) {
      *end = absl::StrCat("step ", step, ": '", skill, "' ", StateWord(res.state()),
                          res.reason().empty() ? "" : ": ", res.reason());
      return absl::OkStatus();
    }
    e->min_sequence = res.observation_sequence() > 0 ? res.observation_sequence() : LatestSequence(*e) + 1;
    if (res.task_complete()) {
      std::lock_guard<std::mutex> lock(mu_);
      e->report.set_completed(true);
      *end = "task complete";
      return absl::OkStatus();
    }
    if (scripted && step + 1 >= T) {
      *end = "expert sequence executed";
      return absl::OkStatus();
    }
  }
  *end = absl::StrCat("step limit (", e->max_steps, ") reached");
  return absl::OkStatus();
}

v1::CommandResult GatewayCore::Execute(Episode* e, const std::string& skill, const std::string& decision_id, int step,
                                       const std::function<bool()>& client_gone) {
  std::unique_lock<std::mutex> lock(mu_);
  auto owned = std::make_unique<Command>();
  v1::CommandResult& r = owned->result;
  r.set_command_id(util::NewUuid());
  r.set_robot_id(e->robot_id);
  r.set_skill(skill);
  r.set_decision_id(decision_id);
  r.set_episode_id(e->id);
  r.set_step(step);
  *r.mutable_sent() = NowTimestamp();
  Robot* robot = FindRobotLocked(e->robot_id);
  std::string stop = StopReasonLocked(*e, client_gone);
  if (stop.empty() && !robot->command_id.empty())
    stop = absl::StrCat("command ", robot->command_id, " is still in flight");
  if (!stop.empty()) {
    r.set_state(v1::COMMAND_STATE_REJECTED);
    r.set_reason(absl::StrCat("not sent: ", stop));
    *r.mutable_ended() = NowTimestamp();
    return InsertCommandLocked(std::move(owned))->result;
  }
  r.set_session_id(robot->session_id);
  r.set_sequence(robot->next_sequence++);
  r.set_state(v1::COMMAND_STATE_SENT);
  owned->deadline = Clock::now() + std::chrono::milliseconds(e->command_timeout_ms);
  v1::GatewayMessage m;
  auto* sc = m.mutable_command();
  sc->set_command_id(r.command_id());
  sc->set_skill(skill);
  for (const auto& a : SkillArguments(skill)) sc->add_args(a);
  SetWallIn(sc->mutable_deadline(), e->command_timeout_ms);
  sc->set_decision_id(decision_id);
  sc->set_episode_id(e->id);
  sc->set_step(step);
  sc->set_sequence(r.sequence());
  Command* c = InsertCommandLocked(std::move(owned));
  robot->command_id = c->result.command_id();
  robot->at_observation_pose = false;
  if (!robot->link || !robot->link->Send(m, false)) {
    FinalizeLocked(c, v1::COMMAND_STATE_REJECTED, "controller stream closed; not sent");
    return c->result;
  }
  {
    v1::EpisodeEvent ev = EventFor(*e, "command", step, absl::StrCat("sequence ", c->result.sequence()));
    ev.set_skill(skill);
    ev.set_command_id(c->result.command_id());
    ev.set_decision_id(decision_id);
    ev.set_command_state(v1::COMMAND_STATE_SENT);
    EmitLocked(std::move(ev));
  }
  Log(Fields({{"event", "command_sent"}, {"command_id", c->result.command_id()}, {"robot_id", e->robot_id},
              {"skill", skill}, {"sequence", c->result.sequence()}, {"episode_id", e->id}, {"step", step}}));

  Clock::time_point give_up{};
  std::string cancel_why;
  bool timed_out = false;
  while (!IsFinalState(c->result.state())) {
    const auto now = Clock::now();
    if (!c->cancel_sent) {
      // E-stop and a lost controller finalize the command themselves; an abort or a
      // deadline cancels it on the stream and waits for the controller's answer.
      stop = StopReasonLocked(*e, client_gone);
      if (stop.empty() && now >= c->deadline) {
        stop = absl::StrCat("deadline of ", e->command_timeout_ms, " ms exceeded");
        timed_out = true;
      }
      if (!stop.empty()) {
        v1::GatewayMessage cm;
        cm.mutable_cancel()->set_command_id(c->result.command_id());
        cm.mutable_cancel()->set_reason(stop);
        if (robot->link && robot->session_id == c->result.session_id()) robot->link->Send(cm, false);
        c->cancel_sent = true;
        cancel_why = stop;
        give_up = now + std::chrono::milliseconds(options_.cancel_grace_ms);
      }
    } else if (now >= give_up) {
      FinalizeLocked(c, timed_out ? v1::COMMAND_STATE_REJECTED : v1::COMMAND_STATE_CANCELED,
                     absl::StrCat(cancel_why, "; the controller did not confirm the cancel within ",
                                  options_.cancel_grace_ms, " ms"));
      break;
    }
    cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
  return c->result;
}

namespace {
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
}  // namespace

void GatewayCore::StoreCommand(Episode* e, const v1::CommandResult& c) {
  if (!peers_.put_command) return;
  const absl::Status last =
      PersistWithRetries<v1::CommandResult>([&] { return peers_.put_command(c); });
  if (last.ok()) return;
  Log(Fields({{"event", "command_not_stored"}, {"command_id", c.command_id()}, {"episode_id", e->id},
              {"error", std::string(last.message())}}));
  std::lock_guard<std::mutex> lock(mu_);
  v1::EpisodeEvent ev = EventFor(*e, "store_error", c.step(),
                                 absl::StrCat("command ", c.command_id(), " not stored: ", last.ToString()));
  ev.set_command_id(c.command_id());
  EmitLocked(std::move(ev));
}

void GatewayCore::StoreReport(Episode* e) {
  if (!peers_.put_report) return;
  v1::EpisodeReport report;
  {
    std::lock_guard<std::mutex> lock(mu_);
    report = e->report;
  }
  const absl::Status last =
      PersistWithRetries<v1::EpisodeReport>([&] { return peers_.put_report(report); });
  if (last.ok()) return;
  Log(Fields({{"event", "report_not_stored"}, {"episode_id", e->id}, {"error", std::string(last.message())}}));
  std::lock_guard<std::mutex> lock(mu_);
  EmitLocked(EventFor(*e, "store_error", -1, absl::StrCat("episode report not stored: ", last.ToString())));
}

void GatewayCore::EndEpisode(Episode* e, const std::string& reason) {
  std::lock_guard<std::mutex> lock(mu_);
  e->running = false;
  e->awaiting = false;
  e->report.set_running(false);
  e->report.set_end_reason(reason);
  if (e->mode == v1::EPISODE_MODE_EVALUATION && e->report.expert_steps() > 0)
    e->report.set_completion_rate(static_cast<double>(e->report.correct_prefix()) / e->report.expert_steps());
  Robot* r = FindRobotLocked(e->robot_id);
  if (r && r->episode_id == e->id) {
    r->episode_id.clear();
    r->ready.reset();
    if (r->link && r->session_id == e->session_id) {
      v1::GatewayMessage m;
      m.mutable_end_episode()->set_episode_id(e->id);
      m.mutable_end_episode()->set_reason(reason);
      r->link->Send(m, false);
    }
  }
  v1::EpisodeEvent ev = EventFor(*e, "ended", -1, reason);
  EmitLocked(std::move(ev));
  Log(Fields({{"event", "episode_ended"}, {"episode_id", e->id}, {"reason", reason},
              {"steps", e->report.steps_size()}, {"completed", e->report.completed()},
              {"completion_rate", e->report.completion_rate()}}));
}

absl::StatusOr<v1::EpisodeReport> GatewayCore::GetEpisodeReport(const std::string& id) const {
  if (id.empty()) return absl::InvalidArgumentError("episode_id is required");
  std::lock_guard<std::mutex> lock(mu_);
  auto it = episodes_.find(id);
  if (it == episodes_.end()) return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
  return it->second->report;
}

namespace {
absl::Status NotRunning(const std::string& id) {
  return absl::FailedPreconditionError(absl::StrCat("episode '", id, "' has ended"));
}
}  // namespace

absl::StatusOr<v1::StepOutcome> GatewayCore::Step(const std::string& id, const std::function<bool()>& client_gone) {
  if (id.empty()) return absl::InvalidArgumentError("episode_id is required");
  std::unique_lock<std::mutex> lock(mu_);
  auto it = episodes_.find(id);
  if (it == episodes_.end()) return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
  std::shared_ptr<Episode> e = it->second;
  if (!e->running) return NotRunning(id);
  const int before = e->report.steps_size();
  if (e->awaiting && !e->verdict_busy && !e->verdict_skill) {
    e->verdict_skill = e->pending_skill;
    e->verdict_overridden = false;
    e->verdict_note.clear();
    v1::EpisodeEvent ev = EventFor(*e, "approved", before, "approved by Step");
    ev.set_skill(e->pending_skill);
    ev.set_decision_id(e->pending_decision);
    EmitLocked(std::move(ev));
  } else if (e->paused) {
    ++e->step_tokens;
  } else {
    return absl::FailedPreconditionError(absl::StrCat(
        "episode '", id, "' is running; Pause it first (or Step a supervised episode while it awaits approval)"));
  }
  cv_.notify_all();
  while (e->report.steps_size() <= before && e->running) {
    if (client_gone && client_gone()) return absl::CancelledError("caller went away");
    cv_.wait_for(lock, std::chrono::milliseconds(50));
  }
  if (e->report.steps_size() > before) return e->report.steps(before);
  return absl::FailedPreconditionError(
      absl::StrCat("episode '", id, "' ended before the step completed: ", e->report.end_reason()));
}

absl::StatusOr<v1::ApproveResponse> GatewayCore::Approve(const v1::ApproveRequest& req) {
  if (req.episode_id().empty()) return absl::InvalidArgumentError("episode_id is required");
  std::lock_guard<std::mutex> lock(mu_);
  auto it = episodes_.find(req.episode_id());
  if (it == episodes_.end())
    return absl::NotFoundError(absl::StrCat("episode '", req.episode_id(), "' is unknown to the gateway"));
  Episode* e = it->second.get();
  if (!e->running) return NotRunning(req.episode_id());
  if (!e->awaiting || e->verdict_busy || e->verdict_skill)
    return absl::FailedPreconditionError(absl::StrCat("episode '", req.episode_id(), "' (", ModeName(e->mode),
                                                      ") is not waiting for approval"));
  if (!req.decision_id().empty() && req.decision_id() != e->pending_decision)
    return absl::FailedPreconditionError(absl::StrCat("the pending decision is ", e->pending_decision, ", not ",
                                                      req.decision_id(), "; nothing approved"));
  e->verdict_skill = e->pending_skill;
  e->verdict_overridden = false;
  e->verdict_note.clear();
  v1::EpisodeEvent ev = EventFor(*e, "approved", e->report.steps_size(),
                                 absl::StrCat("approved by ", req.operator_id().empty() ? "operator" : req.operator_id()));
  ev.set_skill(e->pending_skill);
  ev.set_decision_id(e->pending_decision);
  EmitLocked(std::move(ev));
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
    std::lock_guard<std::mutex> lock(mu_);
    auto it = episodes_.find(req.episode_id());
    if (it == episodes_.end())
      return absl::NotFoundError(absl::StrCat("episode '", req.episode_id(), "' is unknown to the gateway"));
    e = it->second;
    if (!e->running) return NotRunning(req.episode_id());
    if (!e->awaiting || e->verdict_busy || e->verdict_skill)
      return absl::FailedPreconditionError(absl::StrCat("episode '", req.episode_id(), "' (", ModeName(e->mode),
                                                        ") is not waiting for approval; nothing to override"));
    if (!req.decision_id().empty() && req.decision_id() != e->pending_decision)
      return absl::FailedPreconditionError(absl::StrCat("the pending decision is ", e->pending_decision, ", not ",
                                                        req.decision_id(), "; nothing overridden"));
    if (!e->library_skills.count(req.skill()))
      return absl::InvalidArgumentError(absl::StrCat("skill '", req.skill(), "' is not in the skill library of task '",
                                                     e->task, "': ",
                                                     absl::StrJoin(e->library_skills, ", ")));
    Robot* r = FindRobotLocked(e->robot_id);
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
  auto stored = peers_.put_override(o);
  std::lock_guard<std::mutex> lock(mu_);
  e->verdict_busy = false;
  cv_.notify_all();
  if (!stored.ok()) return stored.status();
  if (!e->awaiting)
    return absl::FailedPreconditionError(absl::StrCat("override ", stored->override_id(),
                                                      " is stored, but the episode stopped waiting before it could "
                                                      "be executed: ", e->report.end_reason()));
  e->verdict_skill = req.skill();
  e->verdict_overridden = true;
  e->verdict_note = absl::StrCat("override ", stored->override_id(), req.reason().empty() ? "" : ": ", req.reason());
  v1::EpisodeEvent ev = EventFor(*e, "override", e->report.steps_size(),
                                 absl::StrCat("'", e->pending_skill, "' replaced by '", req.skill(), "'",
                                              req.operator_id().empty() ? "" : " by ", req.operator_id()));
  ev.set_skill(req.skill());
  ev.set_decision_id(e->pending_decision);
  EmitLocked(std::move(ev));
  v1::OverrideResponse out;
  out.set_override_id(stored->override_id());
  return out;
}

absl::Status GatewayCore::Pause(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = episodes_.find(id);
  if (it == episodes_.end()) return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
  if (!it->second->running) return NotRunning(id);
  if (!it->second->paused) {
    it->second->paused = true;
    EmitLocked(EventFor(*it->second, "paused", -1, "pauses after the current command"));
  }
  return absl::OkStatus();
}

absl::Status GatewayCore::Resume(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = episodes_.find(id);
  if (it == episodes_.end()) return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
  if (!it->second->running) return NotRunning(id);
  if (it->second->paused) {
    it->second->paused = false;
    it->second->step_tokens = 0;
    EmitLocked(EventFor(*it->second, "resumed", -1, ""));
  }
  return absl::OkStatus();
}

absl::Status GatewayCore::AbortEpisode(const std::string& id, const std::string& reason) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = episodes_.find(id);
  if (it == episodes_.end()) return absl::NotFoundError(absl::StrCat("episode '", id, "' is unknown to the gateway"));
  if (!it->second->running) return NotRunning(id);
  it->second->abort_reason = reason.empty() ? "by operator" : reason;
  EmitLocked(EventFor(*it->second, "aborting", -1, it->second->abort_reason));
  return absl::OkStatus();
}

}  // namespace concepttree::services
