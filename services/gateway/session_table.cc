#include "services/gateway/session_table.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/util/identifier.h"
#include "common/util/uuid.h"

namespace concepttree::services {

absl::Status SessionTable::Validate(const v1::RegisterController& reg) {
  if (reg.robot_id().empty()) return absl::InvalidArgumentError("register.robot_id is required");
  if (absl::Status s = util::CheckIdentifier("register.robot_id", reg.robot_id()); !s.ok()) return s;
  if (reg.skills_size() == 0)
    return absl::InvalidArgumentError(
        absl::StrCat("register.skills is empty; robot '", reg.robot_id(), "' must name the skills it can execute"));
  for (const auto& s : reg.skills())
    if (s.empty()) return absl::InvalidArgumentError("register.skills has an empty skill name");
  if (reg.heartbeat_ms() < 0 || reg.heartbeat_ms() > 10000)
    return absl::InvalidArgumentError(
        absl::StrCat("register.heartbeat_ms must be in [0, 10000] (0 = 1000), got ", reg.heartbeat_ms()));
  return absl::OkStatus();
}

absl::StatusOr<RobotSession*> SessionTable::Open(const v1::RegisterController& reg,
                                                 std::shared_ptr<ControllerLink> link, GatewayClock::time_point now) {
  if (absl::Status s = Validate(reg); !s.ok()) return s;
  RobotSession* r = FindOrAdd(reg.robot_id(), now);
  if (!r)
    return absl::ResourceExhaustedError(absl::StrCat("the gateway already knows ", kMaxRobots,
                                                     " robots; robot '", reg.robot_id(), "' cannot register"));
  if (r->connected())
    return absl::AlreadyExistsError(absl::StrCat(
        "robot '", reg.robot_id(), "' already has a controller session (", r->session_id, ", last message ",
        SilentMs(*r, now), " ms ago); one session per robot: stop the other controller, or wait until the "
        "gateway marks a silent one lost (after ", LostAfterMs(*r), " ms)"));
  r->session_id = util::NewUuid();
  r->link = std::move(link);
  r->skills = std::set<std::string>(reg.skills().begin(), reg.skills().end());
  r->tasks.assign(reg.tasks().begin(), reg.tasks().end());
  r->description = reg.description();
  r->heartbeat_ms = reg.heartbeat_ms() > 0 ? reg.heartbeat_ms() : 1000;
  r->last_seen = now;
  r->lost_reason.clear();
  r->at_observation_pose = false;
  r->next_sequence = 1;
  r->command_id.clear();
  r->estop_id.clear();
  r->estop_acknowledged = false;
  session_robot_[r->session_id] = r->robot_id;
  return r;
}

RobotSession* SessionTable::FindOrAdd(const std::string& robot_id, GatewayClock::time_point now) {
  if (robots_.size() >= kMaxRobots && !robots_.count(robot_id)) return nullptr;
  auto& slot = robots_[robot_id];
  if (!slot) {
    slot = std::make_unique<RobotSession>();
    slot->robot_id = robot_id;
    slot->last_seen = now;
  }
  return slot.get();
}

RobotSession* SessionTable::FindRobot(const std::string& robot_id) {
  auto it = robots_.find(robot_id);
  return it == robots_.end() ? nullptr : it->second.get();
}

const RobotSession* SessionTable::FindRobot(const std::string& robot_id) const {
  auto it = robots_.find(robot_id);
  return it == robots_.end() ? nullptr : it->second.get();
}

RobotSession* SessionTable::FindSession(const std::string& session_id) {
  auto it = session_robot_.find(session_id);
  if (it == session_robot_.end()) return nullptr;
  RobotSession* r = FindRobot(it->second);
  return r && r->session_id == session_id ? r : nullptr;
}

std::shared_ptr<ControllerLink> SessionTable::End(RobotSession* r, const std::string& why) {
  session_robot_.erase(r->session_id);
  r->session_id.clear();
  r->command_id.clear();
  r->lost_reason = why;
  r->at_observation_pose = false;
  r->ready.reset();
  std::shared_ptr<ControllerLink> link = std::move(r->link);
  r->link.reset();
  return link;
}

int64_t SessionTable::LostAfterMs(const RobotSession& r) const {
  return std::max<int64_t>(int64_t{lost_after_heartbeats_} * r.heartbeat_ms, min_lost_after_ms_);
}

int64_t SessionTable::SilentMs(const RobotSession& r, GatewayClock::time_point now) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(now - r.last_seen).count();
}

std::vector<RobotSession*> SessionTable::Silent(GatewayClock::time_point now) {
  std::vector<RobotSession*> out;
  for (auto& [id, r] : robots_)
    if (r->connected() && SilentMs(*r, now) > LostAfterMs(*r)) out.push_back(r.get());
  return out;
}

std::vector<std::string> SessionTable::ConnectedIds() const {
  std::vector<std::string> out;
  for (const auto& [id, r] : robots_)
    if (r->connected()) out.push_back(id);
  return out;
}

}  // namespace concepttree::services
