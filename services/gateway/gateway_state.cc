#include "services/gateway/gateway_state.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/uuid.h"
#include "services/common/log_fields.h"

namespace concepttree::services {

GatewayState::GatewayState(GatewayOptions options_in, GatewayPeers peers_in)
    : options(std::move(options_in)),
      peers(std::move(peers_in)),
      sessions(options.lost_after_heartbeats, options.min_lost_after_ms),
      ledger(options.max_results),
      events(options.max_events),
      clock_(options.clock ? options.clock : [] { return GatewayClock::now(); }) {}

void GatewayState::Log(const std::string& fields) const {
  if (options.log) options.log(fields);
}

void GatewayState::EmitLocked(v1::EpisodeEvent ev) {
  events.Emit(std::move(ev));
  cv.notify_all();
}

v1::EpisodeEvent GatewayState::EventFor(const Episode& e, v1::EpisodeEventKind kind, int step,
                                        const std::string& detail) const {
  return EventLog::Make(e.id, e.robot_id, kind, step, detail);
}

std::shared_ptr<Episode> GatewayState::FindEpisodeLocked(const std::string& episode_id) const {
  auto it = episodes.find(episode_id);
  return it == episodes.end() ? nullptr : it->second;
}

void GatewayState::FinalizeLocked(CommandRecord* c, v1::CommandState state, const std::string& reason) {
  if (!CommandLedger::Finalize(c, state, reason)) return;
  RobotSession* r = sessions.FindRobot(c->result.robot_id());
  if (r && r->command_id == c->result.command_id()) r->command_id.clear();
  Log(LogFields({{"event", "command_final"},
                 {"command_id", c->result.command_id()},
                 {"robot_id", c->result.robot_id()},
                 {"skill", c->result.skill()},
                 {"state", StateWord(state)},
                 {"reason", reason},
                 {"episode_id", c->result.episode_id()},
                 {"step", c->result.step()}}));
  if (auto e = FindEpisodeLocked(c->result.episode_id())) {
    v1::EpisodeEvent ev = EventFor(*e, v1::EPISODE_EVENT_COMMAND_UPDATE, c->result.step(), reason);
    ev.set_skill(c->result.skill());
    ev.set_command_id(c->result.command_id());
    ev.set_command_state(state);
    ev.set_progress(c->result.progress());
    ev.set_decision_id(c->result.decision_id());
    EmitLocked(std::move(ev));
  }
  cv.notify_all();
}

void GatewayState::LoseSessionLocked(RobotSession* r, const std::string& why,
                                     std::vector<std::shared_ptr<ControllerLink>>* to_close) {
  if (!r->command_id.empty()) {
    if (auto c = ledger.Find(r->command_id))
      FinalizeLocked(c.get(), v1::COMMAND_STATE_ABORTED, absl::StrCat("controller lost: ", why));
  }
  Log(LogFields({{"event", "session_ended"}, {"robot_id", r->robot_id}, {"session_id", r->session_id}, {"why", why}}));
  if (auto link = sessions.End(r, why)) to_close->push_back(std::move(link));
  cv.notify_all();
}

std::string GatewayState::StopReasonLocked(const Episode& e, const std::function<bool()>& client_gone) const {
  if (shutdown) return "gateway shutting down";
  if (!e.abort_reason.empty()) return absl::StrCat("aborted: ", e.abort_reason);
  const RobotSession* r = sessions.FindRobot(e.robot_id);
  if (!r) return absl::StrCat("robot '", e.robot_id, "' is unknown");
  if (latch.Latched(e.robot_id)) return absl::StrCat("e-stop: ", latch.Reason(e.robot_id));
  if (!r->connected()) return absl::StrCat("controller of robot '", e.robot_id, "' lost: ", r->lost_reason);
  if (r->session_id != e.session_id)
    return absl::StrCat("controller of robot '", e.robot_id, "' reconnected during the episode (new session)");
  if (client_gone && client_gone()) return "the RunEpisode caller went away (canceled or deadline exceeded)";
  return "";
}

void GatewayState::SendStopLocked(RobotSession* r, const std::string& reason) {
  if (!r->link || !r->connected()) return;
  r->estop_id = util::NewUuid();
  r->estop_sent = Now();
  r->estop_acknowledged = false;
  v1::ControllerSessionResponse stop;
  stop.mutable_estop()->set_reason(reason);
  stop.mutable_estop()->set_estop_id(r->estop_id);
  r->link->Send(stop, /*urgent=*/true);
}

}  // namespace concepttree::services
