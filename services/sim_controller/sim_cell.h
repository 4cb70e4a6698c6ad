// The simulated Panda cell: the kitchen of common/sim (scene state with skill
// preconditions and effects, scene geometry, renderer) driven as a robot, and its side
// camera. A skill plays its 50-frame window at `fps` (10 Hz like the real camera; faster
// for tests), every frame goes to the camera sink, and the arm ends back at the
// observation pose. Between skills the camera keeps sending the resting scene at
// `idle_fps`. Faults can be injected for tests.
//
//   auto cell = SimCell::Create({.task = "heat-bread", .seed = 3, .fps = 100}, sink);
//   v1::EpisodeReady r = (*cell)->BeginEpisode(begin);   // initial scene, frame (ep, 0, 0)
//   SkillOutcome o = (*cell)->Execute(command, stop, progress);
//
// Frame tagging: frames of skill window k carry (episode id, step k, window index 1..49);
// the frame that shows the arm back at the observation pose is frame 0 of window k+1
// (episode id, k+1, 0) — the next decision frame — unless the task is complete; resting
// frames in between carry no episode id and step -1, so a recorded episode holds exactly
// its windows. Frame keys (sensor noise) follow sim::GenerateEpisode: frame f of window k
// is key 50k + f, so an expert episode renders the same pixels as the in-memory one.
//
// Thread-safety: as RobotBackend says; the idle camera runs on its own thread.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "common/sim/concepts.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include "services/sim_controller/robot_backend.h"
#include "services/sim_controller/sim_frames.h"

namespace concepttree::simctl {

struct FaultSpec {
  enum class Kind { kNone, kSlowSkill, kDropStream, kAbortSkill, kSilent };
  Kind kind = Kind::kNone;
  // The episode step it hits; -1 = every step.
  int step = 0;
  // slow_skill: the window plays this many times slower (past a short deadline).
  double slow_factor = 20;
  bool Hits(int s) const { return kind != Kind::kNone && (step < 0 || step == s); }
};
// "none", "slow_skill", "drop_stream" (the camera sends nothing after the skill),
// "abort_skill" (ABORTED halfway), "silent" (the controller stops talking: no
// heartbeats, no updates). InvalidArgument otherwise.
absl::StatusOr<FaultSpec> ParseFault(const std::string& kind, int step);

struct SimCellOptions {
  std::string task = "heat-bread";
  sim::Split split = sim::Split::kTest;
  // Scene seed of the first episode (EpisodeBegin.seed overrides; 0 there: seed + n).
  uint64_t seed = 0;
  double fps = sim::kFrameRateHz;
  // Resting camera rate; 0 = no frames between skills.
  double idle_fps = 2;
  FaultSpec fault;
};

class SimCell final : public RobotBackend {
 public:
  using FrameSink = std::function<void(CameraFrame)>;
  // `sink` receives every camera frame in order; it must not block for long.
  static absl::StatusOr<std::unique_ptr<SimCell>> Create(const SimCellOptions& options, FrameSink sink);
  ~SimCell() override;

  std::vector<std::string> Skills() const override;
  std::vector<std::string> Tasks() const override;
  std::string Description() const override;
  bool AtObservationPose() const override;
  v1::EpisodeReady BeginEpisode(const v1::EpisodeBegin& begin) override;
  void EndEpisode(const v1::EpisodeEnd& end) override;
  SkillOutcome Execute(const v1::SkillCommand& command, const std::function<std::string()>& stop,
                       const std::function<void(double)>& progress) override;
  void EStop(const std::string& reason) override;
  bool Silent() const override { return silent_; }

  // The resting camera between skills (a thread); Stop joins it. Idempotent.
  void StartIdleCamera();
  void StopIdleCamera();

  // Concept ground truth of the scene as the decision frame shows it now.
  sim::ConceptTruth DecisionTruth() const;
  std::string StateString() const;
  const sim::TaskSpec& task() const { return *task_; }
  // Scene seed of the current episode (its variation; sim::Kitchen's seed).
  uint64_t scene_seed() const;

 private:
  using Clock = std::chrono::steady_clock;
  SimCell(const SimCellOptions& options, const sim::TaskSpec* task, FrameSink sink);
  void ResetSceneLocked(uint64_t seed);
  // Renders `pose` and hands it to the sink (unless the camera is dropped); returns its
  // sequence number.
  int64_t EmitLocked(const sim::ScenePose& pose, uint64_t key, const std::string& episode, int step,
                     int window_index);
  // Back to rest after an interrupted skill.
  SkillOutcome Interrupted(v1::CommandState state, const std::string& reason, const sim::State& before);
  void IdleLoop();

  const SimCellOptions options_;
  const sim::TaskSpec* task_;
  const FrameSink sink_;

  mutable std::mutex mu_;
  uint64_t scene_seed_ = 0;
  bool has_scene_ = false;
  std::unique_ptr<sim::SceneModel> model_;
  std::unique_ptr<sim::Renderer> renderer_;
  sim::State state_;
  sim::ScenePose pose_;  // what the camera sees now
  std::string episode_;
  uint64_t episodes_started_ = 0;
  int64_t next_sequence_ = 1;
  Clock::time_point last_emit_;
  bool executing_ = false;
  bool estopped_ = false;
  bool camera_dropped_ = false;
  std::atomic<bool> silent_{false};
  std::atomic<bool> stop_idle_{false};
  std::thread idle_;
};

}  // namespace concepttree::simctl
