// The controller sessions: one record per robot (kept after its session ends, so that a
// latched e-stop, the last reason it was lost and ListRobots survive reconnects), one live
// session per robot, heartbeat bookkeeping and lost detection against a given time.
// Not thread-safe: the gateway's mutex guards it (GatewayState).
#pragma once

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/gateway/gateway_options.h"

namespace concepttree::services {

struct RobotSession {
  std::string robot_id;
  std::string session_id;  // empty while disconnected
  std::shared_ptr<ControllerLink> link;
  std::set<std::string> skills;
  std::vector<std::string> tasks;
  std::string description;
  int heartbeat_ms = 1000;  // the controller's promise
  GatewayClock::time_point last_seen;
  std::string lost_reason;
  bool at_observation_pose = false;
  int64_t next_sequence = 1;  // per session
  std::string command_id;     // in flight
  std::string episode_id;     // running
  std::optional<v1::EpisodeReady> ready;
  // The last e-stop sent on this session and whether the controller acknowledged it.
  std::string estop_id;
  GatewayClock::time_point estop_sent;
  bool estop_acknowledged = false;

  bool connected() const { return !session_id.empty(); }
};

class SessionTable {
 public:
  SessionTable(int lost_after_heartbeats, int min_lost_after_ms)
      : lost_after_heartbeats_(lost_after_heartbeats), min_lost_after_ms_(min_lost_after_ms) {}

  // INVALID_ARGUMENT for a bad registration.
  static absl::Status Validate(const v1::RegisterController& registration);
  // A new session (fresh sequence numbers, nothing in flight) for a valid registration;
  // ALREADY_EXISTS while the robot has a live session; RESOURCE_EXHAUSTED for a new robot when
  // the table holds kMaxRobots.
  absl::StatusOr<RobotSession*> Open(const v1::RegisterController& registration, std::shared_ptr<ControllerLink> link,
                                     GatewayClock::time_point now);
  // The robot's record, created (disconnected) when unknown: an e-stop before it connects.
  // nullptr when the robot is unknown and the table already holds kMaxRobots.
  RobotSession* FindOrAdd(const std::string& robot_id, GatewayClock::time_point now);
  static constexpr size_t kMaxRobots = 1024;
  RobotSession* FindRobot(const std::string& robot_id);
  const RobotSession* FindRobot(const std::string& robot_id) const;
  // nullptr when the session ended (lost, closed) or never existed.
  RobotSession* FindSession(const std::string& session_id);
  // Ends the robot's session; returns its link for the caller to close without the lock.
  // The caller settles the command in flight first.
  std::shared_ptr<ControllerLink> End(RobotSession* robot, const std::string& why);
  // A session is lost after this long without a message.
  int64_t LostAfterMs(const RobotSession& robot) const;
  static int64_t SilentMs(const RobotSession& robot, GatewayClock::time_point now);
  // Connected robots silent for longer than LostAfterMs at `now`.
  std::vector<RobotSession*> Silent(GatewayClock::time_point now);
  std::vector<std::string> ConnectedIds() const;
  const std::map<std::string, std::unique_ptr<RobotSession>>& robots() const { return robots_; }

 private:
  const int lost_after_heartbeats_;
  const int min_lost_after_ms_;
  std::map<std::string, std::unique_ptr<RobotSession>> robots_;  // by robot id
  std::map<std::string, std::string> session_robot_;             // live session id -> robot id
};

}  // namespace concepttree::services
