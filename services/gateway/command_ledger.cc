#include "services/gateway/command_ledger.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/util/elapsed.h"
#include "common/util/uuid.h"
#include "services/common/timestamp.h"

namespace concepttree::services {

std::shared_ptr<CommandRecord> CommandLedger::Draft(const std::string& robot_id, const std::string& skill,
                                                    const std::string& decision_id, const std::string& episode_id,
                                                    int step) {
  auto c = std::make_shared<CommandRecord>();
  v1::CommandResult& r = c->result;
  r.set_command_id(util::NewUuid());
  r.set_robot_id(robot_id);
  r.set_skill(skill);
  r.set_decision_id(decision_id);
  r.set_episode_id(episode_id);
  r.set_step(step);
  *r.mutable_sent() = NowTimestamp();
  return c;
}

std::shared_ptr<CommandRecord> CommandLedger::Insert(std::shared_ptr<CommandRecord> c) {
  const std::string id = c->result.command_id();
  commands_[id] = c;
  order_.push_back(id);
  while (commands_.size() > max_results_ && !order_.empty()) {
    auto it = commands_.find(order_.front());
    if (it != commands_.end() && !it->second->final()) break;
    if (it != commands_.end()) commands_.erase(it);
    order_.pop_front();
  }
  return c;
}

std::shared_ptr<CommandRecord> CommandLedger::Find(const std::string& command_id) const {
  auto it = commands_.find(command_id);
  return it == commands_.end() ? nullptr : it->second;
}

absl::StatusOr<v1::CommandResult> CommandLedger::Get(const std::string& command_id) const {
  auto c = Find(command_id);
  if (!c)
    return absl::NotFoundError(absl::StrCat("command ", command_id,
                                            " is unknown to this gateway (never issued, or evicted after ",
                                            max_results_, " newer results)"));
  return c->result;
}

bool CommandLedger::Finalize(CommandRecord* c, v1::CommandState state, const std::string& reason) {
  if (c->final()) return false;
  c->result.set_state(state);
  c->result.set_reason(reason);
  *c->result.mutable_ended() = NowTimestamp();
  return true;
}

absl::StatusOr<CommandLedger::Update> CommandLedger::Apply(CommandRecord* c, const v1::CommandUpdate& u) {
  if (c->final()) return Update::kIgnored;  // final states never change; late updates are ignored
  if (c->answered_ms == 0 && c->sent_at != std::chrono::steady_clock::time_point{})
    c->answered_ms = util::MillisecondsSince(c->sent_at);
  switch (u.state()) {
    case v1::COMMAND_STATE_ACCEPTED:
      if (c->result.state() == v1::COMMAND_STATE_SENT) c->result.set_state(v1::COMMAND_STATE_ACCEPTED);
      return Update::kProgress;
    case v1::COMMAND_STATE_EXECUTING:
      c->result.set_state(v1::COMMAND_STATE_EXECUTING);
      c->result.set_progress(std::clamp(u.progress(), 0.0, 1.0));
      return Update::kProgress;
    case v1::COMMAND_STATE_SUCCEEDED:
    case v1::COMMAND_STATE_ABORTED:
    case v1::COMMAND_STATE_CANCELED:
      if (u.state() == v1::COMMAND_STATE_SUCCEEDED) {
        c->result.set_progress(1.0);
        c->result.set_task_complete(u.task_complete());
      }
      c->result.set_at_observation_pose(u.at_observation_pose());
      c->result.set_observation_sequence(u.observation_sequence());
      return Update::kFinal;
    default:
      return absl::InvalidArgumentError(absl::StrCat("command ", u.command_id(), ": a controller may not report ",
                                                     v1::CommandState_Name(u.state())));
  }
}

}  // namespace concepttree::services
