// Frame ingest: validation, paper preprocessing (center crop + 256x256), the latest
// frame per robot and camera, and persistence through a bounded queue drained by a
// writer thread. When the store lags and the queue is full, the stream reader waits up
// to `backpressure_wait_ms` (gRPC flow control then slows the camera), then drops the
// oldest queued frame and counts it — the latest frame for decisions is never stale.
//
//   IngestEngine engine({.queue_depth = 64}, persist_fn);
//   engine.Accept(stream_key, frame);     // from the stream handler
//   ASSIGN_OR_RETURN(v1::Frame f, engine.Latest("panda-1", "side", 0, 0));
//   ASSIGN_OR_RETURN(v1::Frame g, engine.Latest(request_with_wait_ms, cancelled));  // push
//
// The latest frame is kept as the preprocessed 256x256 RGB8, raw: the decision path decodes
// the camera's image once, here. The writer thread encodes PNG for the store.
//
// Thread-safety: all methods are thread-safe.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/ingest.pb.h"

namespace concepttree::services {

struct IngestOptions {
  int queue_depth = 64;
  int backpressure_wait_ms = 200;
  bool persist = true;
  // Also store frames that belong to no episode (the camera between episodes and while a
  // skill plays past its window). Off: those are kept only as the latest frame, so the
  // store holds what training uses, each skill's window.
  bool persist_untagged = false;
  // A frame more than this far ahead of its stream's last sequence is refused (a forged
  // 2^63-1 would otherwise hold the "latest" slot against every real frame).
  int64_t max_sequence_gap = 100000;
  // Distinct (robot, camera) streams kept; a frame of a new one beyond it is refused
  // (RESOURCE_EXHAUSTED), so ids made up by a client cannot grow the table without bound.
  size_t max_streams = 256;
};

// One camera stream as the ingest sees it: the robot and camera its first frame named and the
// last sequence it accepted. Every frame of a stream must name the same robot and camera and
// carry a sequence above the last (by at most IngestOptions::max_sequence_gap); a new stream
// (a restarted camera) starts again from any sequence >= 0.
struct StreamCursor {
  std::string robot, camera;
  int64_t last_sequence = -1;
  bool started = false;
};

class IngestEngine {
 public:
  using PersistFn = std::function<absl::StatusOr<v1::Frame>(const v1::Frame&)>;
  IngestEngine(IngestOptions options, PersistFn persist);
  ~IngestEngine();

  // Validates and preprocesses one frame of the stream `cursor` follows; InvalidArgument for a
  // bad frame (the stream goes on; the frame counts as invalid): bad ids, a frame of another
  // robot or camera than the stream's, a sequence that does not increase or jumps too far,
  // an undecodable or oversized image. The stream's accepted frames become the latest frame.
  absl::Status Accept(const v1::Frame& frame, StreamCursor& cursor);
  void CloseStream(const std::string& robot, const std::string& camera);

  // The latest frame, answered at once.
  absl::StatusOr<v1::Frame> Latest(const std::string& robot, const std::string& camera, int64_t max_age_ms,
                                   int64_t min_sequence);
  // The same with GetLatestFrameRequest's waits: up to `wait_ms` for an acceptable frame and,
  // once one is there, up to `stored_wait_ms` for its frame_id; woken by every new or stored
  // frame, so it answers as soon as the frame exists. `cancelled` (the caller gave up) is
  // checked at least every 50 ms; the last error is answered when the wait ends.
  absl::StatusOr<v1::GetLatestFrameResponse> Latest(const v1::GetLatestFrameRequest& request,
                                                   const std::function<bool()>& cancelled = {});
  v1::StreamStats Stats(const std::string& robot, const std::string& camera);
  std::vector<v1::StreamStats> AllStats();
  void Stop();

 private:
  struct Queued {
    v1::Frame frame;
    std::chrono::steady_clock::time_point received;
  };
  struct StreamState {
    v1::StreamStats stats;
    v1::Frame latest;
    std::chrono::steady_clock::time_point latest_at;
    bool has_latest = false;
    bool latest_will_store = false;  // queued for the store (tagged, persistence on)
    double latency_sum_ms = 0;
  };
  void Writer();
  absl::StatusOr<v1::Frame> PersistAsPng(v1::Frame frame);  // the raw latest form → PNG → persist_
  absl::Status CheckStreamOrder(const v1::Frame& in, const std::string& camera, const StreamCursor& cursor) const;
  StreamState& State(const std::string& robot, const std::string& camera);
  absl::StatusOr<v1::Frame> LatestLocked(const std::string& robot, const std::string& camera, int64_t max_age_ms,
                                         int64_t min_sequence, bool* will_store);

  IngestOptions options_;
  PersistFn persist_;
  std::mutex mu_;
  std::condition_variable cv_;       // queue not empty / stop
  std::condition_variable space_cv_; // queue has space
  std::condition_variable frame_cv_; // a new latest frame, a frame stored, stop
  std::deque<Queued> queue_;
  std::map<std::pair<std::string, std::string>, StreamState> streams_;
  bool stop_ = false;
  std::thread writer_;
};

}  // namespace concepttree::services
