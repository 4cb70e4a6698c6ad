#include "services/sim_controller/bench_robot.h"

#include "concepttree/v1/ingest.grpc.pb.h"
#include "services/common/server.h"

namespace concepttree::simctl {
namespace {

constexpr size_t kKeptSendTimes = 4096;

void SetNow(google::protobuf::Timestamp* ts) {
  const int64_t ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::system_clock::now().time_since_epoch())
                         .count();
  ts->set_seconds(ns / 1000000000);
  ts->set_nanos(static_cast<int32_t>(ns % 1000000000));
}

}  // namespace

BenchRobot::BenchRobot(BenchRobotOptions options) : options_(std::move(options)) {}

BenchRobot::~BenchRobot() { Stop(); }

void BenchRobot::StartCamera() {
  if (!camera_.joinable()) camera_ = std::thread([this] { CameraLoop(); });
}

void BenchRobot::Stop() {
  stop_ = true;
  if (camera_.joinable()) camera_.join();
}

std::optional<BenchRobot::Clock::time_point> BenchRobot::SentAt(int64_t sequence) const {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = sent_at_.rbegin(); it != sent_at_.rend(); ++it)
    if (it->first == sequence) return it->second;
  return std::nullopt;
}

std::optional<BenchRobot::Clock::time_point> BenchRobot::TakeStart(const std::string& command_id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = started_.find(command_id);
  if (it == started_.end()) return std::nullopt;
  const auto t = it->second;
  started_.erase(it);
  return t;
}

v1::EpisodeReady BenchRobot::BeginEpisode(const v1::EpisodeBegin& begin) {
  std::lock_guard<std::mutex> lock(mu_);
  episode_id_ = begin.episode_id();
  v1::EpisodeReady r;
  r.set_episode_id(begin.episode_id());
  r.set_ok(true);
  r.set_at_observation_pose(true);
  r.set_observation_sequence(next_sequence_);
  return r;
}

void BenchRobot::EndEpisode(const v1::EpisodeEnd&) {
  std::lock_guard<std::mutex> lock(mu_);
  episode_id_.clear();
}

SkillOutcome BenchRobot::Execute(const v1::SkillCommand& command, const std::function<std::string()>&,
                                 const std::function<void(double)>&) {
  std::lock_guard<std::mutex> lock(mu_);
  // Bounded: a driver that stopped reading start times (it ended) must not grow the map.
  if (started_.size() < 100000) started_[command.command_id()] = Clock::now();
  SkillOutcome o;
  o.observation_sequence = next_sequence_;  // the next decision waits for the next frame
  return o;
}

void BenchRobot::CameraLoop() {
  while (!stop_) {
    if (!StreamUntilFailure() && !stop_) {
      ++stream_errors_;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
}

// One StreamFrames call: frames at options_.hz until Stop (true) or a failed write (false).
bool BenchRobot::StreamUntilFailure() {
  auto stub = v1::IngestService::NewStub(services::MakeChannel(options_.ingest_address));
  grpc::ClientContext ctx;
  v1::StreamFramesResponse stats;
  auto writer = stub->StreamFrames(&ctx, &stats);
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.hz));
  auto next = Clock::now();
  size_t k = 0;
  bool ok = true;
  while (!stop_) {
    std::this_thread::sleep_until(next);
    v1::StreamFramesRequest item;
    v1::Frame& f = *item.mutable_frame();
    f = options_.frames[k++ % options_.frames.size()];
    f.set_robot_id(options_.robot_id);
    f.set_camera_id(options_.camera_id);
    SetNow(f.mutable_capture_time());
    int64_t sequence;
    {
      std::lock_guard<std::mutex> lock(mu_);
      sequence = next_sequence_++;
      if (options_.tag_frames) f.set_episode_id(episode_id_);
      sent_at_.emplace_back(sequence, Clock::now());
      if (sent_at_.size() > kKeptSendTimes) sent_at_.pop_front();
    }
    f.set_sequence(sequence);
    if (!writer->Write(item)) {
      ok = false;
      break;
    }
    ++sent_;
    next += period;
    if (const auto now = Clock::now(); now > next + period) {  // fell behind: skip the missed ticks
      missed_ += (now - next) / period;
      next = now;
    }
  }
  if (ok) writer->WritesDone();
  writer->Finish();
  return ok;
}

}  // namespace concepttree::simctl
