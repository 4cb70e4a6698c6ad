// What a Panda controller process must provide to speak the gateway protocol through
// ControllerClient: the simulated cell implements it here; a bridge beside libfranka or a
// HIL-SERL skill actor implements the same five calls (docs/ROBOT.md).
//
// Thread-safety: BeginEpisode / EndEpisode / Execute are called one at a time from the
// client's executor thread; EStop from its reader thread while Execute may run;
// AtObservationPose from its heartbeat thread. Implementations synchronise accordingly.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "concepttree/v1/gateway.pb.h"

namespace concepttree::simctl {

struct SkillOutcome {
  // SUCCEEDED, ABORTED or CANCELED.
  v1::CommandState state = v1::COMMAND_STATE_SUCCEEDED;
  std::string reason;
  bool at_observation_pose = true;
  bool task_complete = false;
  // First camera frame with the arm back at the observation pose (0: unknown).
  int64_t observation_sequence = 0;
};

class RobotBackend {
 public:
  virtual ~RobotBackend() = default;
  virtual std::vector<std::string> Skills() const = 0;
  // Tasks whose scene this robot can run (empty: any).
  virtual std::vector<std::string> Tasks() const = 0;
  virtual std::string Description() const = 0;
  virtual bool AtObservationPose() const = 0;
  // Sets the scene up and brings the arm to the observation pose; blocks until done.
  virtual v1::EpisodeReady BeginEpisode(const v1::EpisodeBegin& begin) = 0;
  virtual void EndEpisode(const v1::EpisodeEnd& end) = 0;
  // Runs one skill to its end; blocks. `stop` returns a non-empty reason when the skill
  // must stop now (cancel, e-stop, gateway gone); `progress` reports EXECUTING in [0, 1].
  // The arm is back at the observation pose before SUCCEEDED is returned.
  virtual SkillOutcome Execute(const v1::SkillCommand& command, const std::function<std::string()>& stop,
                               const std::function<void(double)>& progress) = 0;
  // Emergency stop; returns at once (Execute then sees `stop`).
  virtual void EStop(const std::string& reason) = 0;
  // Fault injection: while true the client sends nothing (no heartbeats, no updates).
  virtual bool Silent() const { return false; }
};

}  // namespace concepttree::simctl
