// A robot for `ctree bench decide`: it streams pre-encoded camera frames to ingest at a fixed
// rate and completes every skill the moment it starts, so that the stack decides on every
// frame. What is measured is the stack (camera stream -> ingest -> gateway -> policy ->
// controller), not a renderer or an arm. It keeps every frame's send time and every
// command's start time, so a decision's end-to-end latency is "frame written to the camera
// stream -> command started at the controller".
//
//   BenchRobot robot({.ingest_address = "127.0.0.1:50051", .robot_id = "bench-0", .task = "heat-bread",
//                     .skills = library_skills, .frames = wire_frames, .hz = 10});
//   robot.StartCamera();
//   ControllerClient client({.gateway_address = gw, .robot_id = "bench-0"}, &robot);   // as any robot
//   ...
//   auto sent = robot.SentAt(step.frame_sequence());  auto started = robot.TakeStart(step.command_id());
//
// Thread-safety: every method is thread-safe.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "concepttree/v1/common.pb.h"
#include "services/sim_controller/robot_backend.h"

namespace concepttree::simctl {

struct BenchRobotOptions {
  std::string ingest_address = "127.0.0.1:50051";
  std::string robot_id = "bench-0";
  std::string camera_id = "side";
  std::string task;
  std::vector<std::string> skills;
  // Camera frames as they go on the wire (encoded once); streamed in turn. Sequence, capture
  // time and episode id are set per frame.
  std::vector<v1::Frame> frames;
  double hz = 10;
  // Frames carry the running episode's id, so ingest stores them and decisions link to
  // them (as in production); false: the latest frame only.
  bool tag_frames = true;
};

class BenchRobot : public RobotBackend {
 public:
  using Clock = std::chrono::steady_clock;
  explicit BenchRobot(BenchRobotOptions options);
  ~BenchRobot() override;

  // Starts the camera thread (reopens the stream after a failure, every 200 ms).
  void StartCamera();
  void Stop();

  std::optional<Clock::time_point> SentAt(int64_t sequence) const;
  // The start time of a command (removed: each is read once).
  std::optional<Clock::time_point> TakeStart(const std::string& command_id);
  int64_t frames_sent() const { return sent_; }
  // Camera ticks missed because the stream write took longer than a period.
  int64_t ticks_missed() const { return missed_; }
  int64_t stream_errors() const { return stream_errors_; }

  std::vector<std::string> Skills() const override { return options_.skills; }
  std::vector<std::string> Tasks() const override { return {options_.task}; }
  std::string Description() const override { return "bench robot (replayed frames, skills complete at once)"; }
  bool AtObservationPose() const override { return true; }
  v1::EpisodeReady BeginEpisode(const v1::EpisodeBegin& begin) override;
  void EndEpisode(const v1::EpisodeEnd& end) override;
  SkillOutcome Execute(const v1::SkillCommand& command, const std::function<std::string()>& stop,
                       const std::function<void(double)>& progress) override;
  void EStop(const std::string&) override {}

 private:
  void CameraLoop();
  bool StreamUntilFailure();

  const BenchRobotOptions options_;
  mutable std::mutex mu_;
  std::string episode_id_;
  int64_t next_sequence_ = 1;
  std::deque<std::pair<int64_t, Clock::time_point>> sent_at_;  // the last kKeptSendTimes
  std::map<std::string, Clock::time_point> started_;          // command id -> start
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> sent_{0}, missed_{0}, stream_errors_{0};
  std::thread camera_;
};

}  // namespace concepttree::simctl
