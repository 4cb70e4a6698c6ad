// The simulated camera's link to the ingest service: frames are queued (bounded; the
// oldest is dropped when the ingest side lags, as a real camera driver drops frames, and
// frames of no episode go first),
// encoded and written to one IngestService.StreamFrames client stream, reopened after a
// failure.
//
//   CameraStreamer cam({.ingest_address = "127.0.0.1:50051", .robot_id = "panda-1"});
//   cam.Push(frame);   // from the renderer, never blocks
//   cam.Stop();        // closes the stream (WritesDone + Finish)
//
// Thread-safety: Push and Stop from any thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "concepttree/v1/ingest.grpc.pb.h"
#include "services/sim_controller/sim_frames.h"

namespace concepttree::simctl {

struct CameraStreamerOptions {
  std::string ingest_address = "127.0.0.1:50051";
  std::string robot_id = "panda-1";
  std::string camera_id = "side";
  WireFormat format;
  size_t queue_depth = 32;
  std::function<void(const std::string& json_fields)> log;
};

class CameraStreamer {
 public:
  explicit CameraStreamer(CameraStreamerOptions options);
  ~CameraStreamer();
  void Push(CameraFrame frame);
  void Stop();
  int64_t sent() const { return sent_; }
  int64_t dropped() const { return dropped_; }

 private:
  void Run();
  const CameraStreamerOptions options_;
  std::unique_ptr<v1::IngestService::Stub> stub_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<CameraFrame> queue_;
  bool stop_ = false;
  std::atomic<int64_t> sent_{0};
  std::atomic<int64_t> dropped_{0};
  std::thread thread_;
};

}  // namespace concepttree::simctl
