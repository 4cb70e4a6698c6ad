#include "services/ingest/ingest_core.h"

#include <optional>

#include "absl/strings/str_cat.h"
#include "common/image/image.h"
#include "common/pipeline/frames.h"
#include "common/util/elapsed.h"
#include "common/util/identifier.h"
#include "common/util/status_macros.h"
#include "services/common/timestamp.h"

namespace concepttree::services {
IngestEngine::IngestEngine(IngestOptions options, PersistFn persist)
    : options_(options), persist_(std::move(persist)) {
  writer_ = std::thread([this] { Writer(); });
}

IngestEngine::~IngestEngine() { Stop(); }

void IngestEngine::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return;
    stop_ = true;
  }
  cv_.notify_all();
  space_cv_.notify_all();
  frame_cv_.notify_all();
  if (writer_.joinable()) writer_.join();
}

IngestEngine::StreamState& IngestEngine::State(const std::string& robot, const std::string& camera) {
  auto& s = streams_[{robot, camera}];
  s.stats.set_robot_id(robot);
  s.stats.set_camera_id(camera);
  return s;
}

absl::Status IngestEngine::CheckStreamOrder(const v1::Frame& in, const std::string& camera,
                                            const StreamCursor& cursor) const {
  if (cursor.started && (in.robot_id() != cursor.robot || camera != cursor.camera))
    return absl::InvalidArgumentError(absl::StrCat("frame ", in.sequence(), " names ", in.robot_id(), "/", camera,
                                                   " but this stream is ", cursor.robot, "/", cursor.camera));
  if (in.sequence() < 0)
    return absl::InvalidArgumentError(absl::StrCat("frame of ", in.robot_id(), "/", camera, " has negative sequence ",
                                                   in.sequence()));
  if (!cursor.started) return absl::OkStatus();
  if (in.sequence() <= cursor.last_sequence)
    return absl::InvalidArgumentError(absl::StrCat("frame ", in.sequence(), " of ", in.robot_id(), "/", camera,
                                                   " does not follow the stream's last sequence ",
                                                   cursor.last_sequence));
  if (in.sequence() - cursor.last_sequence > options_.max_sequence_gap)
    return absl::InvalidArgumentError(absl::StrCat("frame ", in.sequence(), " of ", in.robot_id(), "/", camera,
                                                   " is more than ", options_.max_sequence_gap,
                                                   " ahead of the stream's last sequence ", cursor.last_sequence));
  return absl::OkStatus();
}

absl::Status IngestEngine::Accept(const v1::Frame& in, StreamCursor& cursor) {
  const std::string camera = in.camera_id().empty() ? "side" : in.camera_id();
  RETURN_IF_ERROR(util::CheckIdentifier("frame robot_id", in.robot_id()));
  RETURN_IF_ERROR(util::CheckIdentifier("frame camera_id", camera));
  if (!in.episode_id().empty()) RETURN_IF_ERROR(util::CheckIdentifier("frame episode_id", in.episode_id()));
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!streams_.count({in.robot_id(), camera}) && streams_.size() >= options_.max_streams)
      return absl::ResourceExhaustedError(absl::StrCat("ingest already follows ", streams_.size(),
                                                       " camera streams (at most ", options_.max_streams,
                                                       "); frame of ", in.robot_id(), "/", camera, " refused"));
    auto& st = State(in.robot_id(), camera);
    st.stats.set_received(st.stats.received() + 1);
    st.stats.set_open(true);
    const absl::Status order = CheckStreamOrder(in, camera, cursor);
    if (!order.ok()) {
      st.stats.set_invalid(st.stats.invalid() + 1);
      st.stats.set_dropped(st.stats.dropped() + 1);
      return order;
    }
  }
  const auto began = std::chrono::steady_clock::now();
  auto prepared = pipeline::PrepareFrame(in);
  if (!prepared.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    auto& st = State(in.robot_id(), camera);
    st.stats.set_invalid(st.stats.invalid() + 1);
    st.stats.set_dropped(st.stats.dropped() + 1);
    return absl::InvalidArgumentError(absl::StrCat("frame ", in.sequence(), " of ", in.robot_id(), "/", camera, ": ",
                                                   prepared.status().message()));
  }
  const cv::Mat rgb = prepared->image.isContinuous() ? prepared->image : prepared->image.clone();  // 256x256 RGB8
  v1::Frame f = in;
  f.set_camera_id(camera);
  f.set_image(reinterpret_cast<const char*>(rgb.data), rgb.total() * rgb.elemSize());
  f.set_encoding(v1::IMAGE_ENCODING_RAW_RGB8);
  f.set_width(prepared->image.cols);
  f.set_height(prepared->image.rows);
  f.mutable_crop()->set_x(prepared->crop.x);
  f.mutable_crop()->set_y(prepared->crop.y);
  f.mutable_crop()->set_side(prepared->crop.side);
  f.mutable_crop()->set_output_size(prepared->image.cols);
  *f.mutable_receive_time() = NowTimestamp();
  const auto now = std::chrono::steady_clock::now();
  f.set_ingest_ms(util::Milliseconds(now - began));

  std::unique_lock<std::mutex> lock(mu_);
  auto& st = State(f.robot_id(), camera);
  cursor.robot = f.robot_id();
  cursor.camera = camera;
  cursor.last_sequence = f.sequence();
  cursor.started = true;
  st.latest = f;
  st.latest_at = now;
  st.has_latest = true;
  st.latest_will_store = options_.persist && (!f.episode_id().empty() || options_.persist_untagged);
  frame_cv_.notify_all();
  if (!st.latest_will_store) return absl::OkStatus();
  // Back-pressure: wait a little for the writer, then drop the oldest queued frame.
  if (static_cast<int>(queue_.size()) >= options_.queue_depth) {
    space_cv_.wait_for(lock, std::chrono::milliseconds(options_.backpressure_wait_ms),
                       [&] { return stop_ || static_cast<int>(queue_.size()) < options_.queue_depth; });
    if (static_cast<int>(queue_.size()) >= options_.queue_depth) {
      const Queued& old = queue_.front();
      auto& ost = State(old.frame.robot_id(), old.frame.camera_id());
      ost.stats.set_dropped(ost.stats.dropped() + 1);
      queue_.pop_front();
    }
  }
  queue_.push_back({std::move(f), now});
  lock.unlock();
  cv_.notify_one();
  return absl::OkStatus();
}

absl::StatusOr<v1::Frame> IngestEngine::PersistAsPng(v1::Frame frame) {
  ASSIGN_OR_RETURN(cv::Mat rgb, image::FromRawRgb8(frame.image(), frame.width(), frame.height(), 3));
  ASSIGN_OR_RETURN(std::string png, image::EncodeImage(rgb));
  frame.set_image(std::move(png));
  frame.set_encoding(v1::IMAGE_ENCODING_PNG);
  frame.clear_ingest_ms();
  return persist_(frame);
}

void IngestEngine::Writer() {
  while (true) {
    Queued q;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stop_ with nothing left to write
      q = std::move(queue_.front());
      queue_.pop_front();
    }
    space_cv_.notify_all();
    auto stored = PersistAsPng(q.frame);
    const double ms =
        util::MillisecondsSince(q.received);
    std::lock_guard<std::mutex> lock(mu_);
    auto& st = State(q.frame.robot_id(), q.frame.camera_id());
    if (stored.ok()) {
      st.stats.set_stored(st.stats.stored() + 1);
      st.latency_sum_ms += ms;
      st.stats.set_mean_latency_ms(st.latency_sum_ms / static_cast<double>(st.stats.stored()));
      st.stats.set_max_latency_ms(std::max(st.stats.max_latency_ms(), ms));
      if (st.has_latest && st.latest.sequence() == stored->sequence()) {
        st.latest.set_frame_id(stored->frame_id());
        frame_cv_.notify_all();
      }
    } else {
      st.stats.set_dropped(st.stats.dropped() + 1);
    }
  }
}

void IngestEngine::CloseStream(const std::string& robot, const std::string& camera) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = streams_.find({robot, camera.empty() ? "side" : camera});
  if (it != streams_.end()) it->second.stats.set_open(false);
}

absl::StatusOr<v1::Frame> IngestEngine::Latest(const std::string& robot, const std::string& camera,
                                               int64_t max_age_ms, int64_t min_sequence) {
  v1::GetLatestFrameRequest q;
  q.set_robot_id(robot);
  q.set_camera_id(camera);
  q.set_max_age_ms(max_age_ms);
  q.set_min_sequence(min_sequence);
  ASSIGN_OR_RETURN(v1::GetLatestFrameResponse r, Latest(q));
  return std::move(*r.mutable_frame());
}

absl::StatusOr<v1::GetLatestFrameResponse> IngestEngine::Latest(const v1::GetLatestFrameRequest& q,
                                                                const std::function<bool()>& cancelled) {
  using Clock = std::chrono::steady_clock;
  const std::string camera = q.camera_id().empty() ? "side" : q.camera_id();
  const auto until = Clock::now() + std::chrono::milliseconds(std::max<int64_t>(0, q.wait_ms()));
  const auto stored_wait = std::chrono::milliseconds(std::max<int64_t>(0, q.stored_wait_ms()));
  std::optional<Clock::time_point> seen;  // when an acceptable frame first showed up
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    bool will_store = false;
    absl::StatusOr<v1::Frame> f = LatestLocked(q.robot_id(), camera, q.max_age_ms(), q.min_sequence(), &will_store);
    const auto now = Clock::now();
    if (f.ok() && !seen) seen = now;
    const bool settled = f.ok() && (f->frame_id() > 0 || !will_store || now - *seen >= stored_wait);
    if (settled || now >= until || stop_ || (cancelled && cancelled())) {
      if (!f.ok()) return f.status();
      v1::GetLatestFrameResponse r;
      *r.mutable_frame() = std::move(*f);
      r.set_will_be_stored(will_store);
      return r;
    }
    auto wake = std::min(until, now + std::chrono::milliseconds(50));
    if (f.ok()) wake = std::min(wake, *seen + stored_wait);
    frame_cv_.wait_until(lock, wake);
  }
}

absl::StatusOr<v1::Frame> IngestEngine::LatestLocked(const std::string& robot, const std::string& camera,
                                                     int64_t max_age_ms, int64_t min_sequence, bool* will_store) {
  auto it = streams_.find({robot, camera});
  if (it == streams_.end() || !it->second.has_latest)
    return absl::NotFoundError(absl::StrCat("no frame received yet from ", robot, "/", camera));
  const auto& s = it->second;
  const auto age = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - s.latest_at);
  if (max_age_ms > 0 && age.count() > max_age_ms)
    return absl::FailedPreconditionError(absl::StrCat("latest frame of ", robot, "/", camera, " is ", age.count(),
                                                      " ms old (limit ", max_age_ms, " ms); is the camera streaming?"));
  if (min_sequence > 0 && s.latest.sequence() < min_sequence)
    return absl::UnavailableError(absl::StrCat("latest frame of ", robot, "/", camera, " has sequence ",
                                               s.latest.sequence(), ", waiting for ", min_sequence));
  *will_store = s.latest_will_store;
  return s.latest;
}

v1::StreamStats IngestEngine::Stats(const std::string& robot, const std::string& camera_in) {
  const std::string camera = camera_in.empty() ? "side" : camera_in;
  std::lock_guard<std::mutex> lock(mu_);
  auto it = streams_.find({robot, camera});
  if (it != streams_.end()) return it->second.stats;
  v1::StreamStats none;
  none.set_robot_id(robot);
  none.set_camera_id(camera);
  return none;
}

std::vector<v1::StreamStats> IngestEngine::AllStats() {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<v1::StreamStats> out;
  for (const auto& [k, s] : streams_) out.push_back(s.stats);
  return out;
}

}  // namespace concepttree::services
