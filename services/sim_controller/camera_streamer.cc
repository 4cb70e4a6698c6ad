#include <algorithm>
#include "services/sim_controller/camera_streamer.h"

#include "absl/strings/str_cat.h"
#include "services/common/server.h"

namespace concepttree::simctl {

CameraStreamer::CameraStreamer(CameraStreamerOptions options)
    : options_(std::move(options)), stub_(v1::IngestService::NewStub(services::MakeChannel(options_.ingest_address))) {
  thread_ = std::thread([this] { Run(); });
}

CameraStreamer::~CameraStreamer() { Stop(); }

void CameraStreamer::Push(CameraFrame frame) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return;
    if (queue_.size() >= options_.queue_depth) {
      // Drop the oldest frame that belongs to no episode, so a lagging link loses camera
      // frames between and after skill windows before it loses a recorded window's frame.
      auto victim = std::find_if(queue_.begin(), queue_.end(), [](const CameraFrame& q) { return q.episode_id.empty(); });
      queue_.erase(victim != queue_.end() ? victim : queue_.begin());
      ++dropped_;
    }
    queue_.push_back(std::move(frame));
  }
  cv_.notify_one();
}

void CameraStreamer::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void CameraStreamer::Run() {
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
    }
    grpc::ClientContext ctx;
    v1::StreamFramesResponse stats;
    auto writer = stub_->StreamFrames(&ctx, &stats);
    bool broken = false;
    bool wrote = false;
    while (!broken) {
      CameraFrame f;
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
        if (stop_ && queue_.empty()) break;
        f = std::move(queue_.front());
        queue_.pop_front();
      }
      auto wire = ToWireFrame(f, options_.robot_id, options_.camera_id, options_.format);
      if (!wire.ok()) {
        ++dropped_;
        continue;
      }
      v1::StreamFramesRequest item;
      *item.mutable_frame() = *std::move(wire);
      if (!writer->Write(item)) {
        broken = true;
        ++dropped_;
        break;
      }
      wrote = true;
      ++sent_;
    }
    if (!broken) writer->WritesDone();
    const grpc::Status st = writer->Finish();
    if (options_.log && (broken || !st.ok()))
      options_.log(absl::StrCat("\"event\":\"camera_stream_closed\",\"code\":", static_cast<int>(st.error_code()),
                                ",\"wrote\":", wrote ? "true" : "false"));
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stop_) return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // ingest down: retry
  }
}

}  // namespace concepttree::simctl
