#include "services/sim_controller/sim_labeler.h"

#include <chrono>
#include <map>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/sha256.h"
#include "services/common/log_fields.h"
#include "services/common/rpc.h"

namespace concepttree::simctl {

namespace {
using Clock = std::chrono::steady_clock;

std::string Fields(const nlohmann::json& j) { return services::LogFields(j); }
}  // namespace

LabelingBackend::LabelingBackend(SimCell* cell, std::unique_ptr<v1::StoreService::StubInterface> store,
                                 SimVlmEndpoint* vlm_endpoint, std::function<void(const std::string&)> log,
                                 LabelerOptions options)
    : cell_(cell), store_(std::move(store)), vlm_endpoint_(vlm_endpoint), log_(std::move(log)), options_(options) {
  worker_ = std::thread([this] { Worker(); });
}

LabelingBackend::~LabelingBackend() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  worker_.join();
}

v1::EpisodeReady LabelingBackend::BeginEpisode(const v1::EpisodeBegin& begin) {
  v1::EpisodeReady ready = cell_->BeginEpisode(begin);
  std::lock_guard<std::mutex> lock(mu_);
  recording_episode_.clear();
  vlm_.reset();
  if (ready.ok() && begin.mode() == v1::EPISODE_MODE_RECORD && !begin.episode_id().empty()) {
    recording_episode_ = begin.episode_id();
    vlm_.emplace(cell_->task(), cell_->scene_seed() ^ sim::kVlmSeedSalt);
  }
  return ready;
}

SkillOutcome LabelingBackend::Execute(const v1::SkillCommand& command, const std::function<std::string()>& stop,
                                      const std::function<void(double)>& progress) {
  std::optional<Job> job;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (vlm_ && command.episode_id() == recording_episode_) {
      // The VLM sees the decision frame: the scene before the skill.
      job.emplace();
      job->episode_id = recording_episode_;
      job->step = command.step();
      job->labels = vlm_->Label(cell_->DecisionTruth(), static_cast<uint64_t>(50 * command.step()));
    }
  }
  SkillOutcome o = cell_->Execute(command, stop, progress);
  if (job && o.state == v1::COMMAND_STATE_SUCCEEDED) {
    std::lock_guard<std::mutex> lock(mu_);
    jobs_.push_back(std::move(*job));
    cv_.notify_all();
  }
  return o;
}

int LabelingBackend::pending_windows() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(jobs_.size()) + (busy_ ? 1 : 0);
}

int64_t LabelingBackend::labeled_frames() const {
  std::lock_guard<std::mutex> lock(mu_);
  return labeled_frames_;
}

int64_t LabelingBackend::labeled_windows() const {
  std::lock_guard<std::mutex> lock(mu_);
  return labeled_windows_;
}

void LabelingBackend::Drain() {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait(lock, [&] { return jobs_.empty() && !busy_; });
}

void LabelingBackend::Worker() {
  while (true) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // stopping, nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
      busy_ = true;
    }
    LabelWindow(job);
    {
      std::lock_guard<std::mutex> lock(mu_);
      busy_ = false;
    }
    cv_.notify_all();
  }
}

void LabelingBackend::LabelWindow(const Job& job) {
  // Wait until the window's frames are stored: all of them, or no new one for quiet_ms.
  const auto give_up = Clock::now() + std::chrono::milliseconds(options_.settle_timeout_ms);
  auto last_growth = Clock::now();
  std::map<int, int64_t> frames;  // window index -> frame id
  std::string error;
  while (true) {
    v1::ListFramesRequest req;
    req.set_episode_id(job.episode_id);
    grpc::ClientContext ctx;
    services::SetDeadline(&ctx, options_.deadline_ms);
    auto reader = store_->ListFrames(&ctx, req);
    std::map<int, int64_t> now;
    const absl::Status s = services::ReadStream<v1::ListFramesResponse>(
        "store.ListFrames", &ctx, reader.get(), [&](const v1::ListFramesResponse& item) {
          const v1::Frame& f = item.frame();
          if (f.has_step() && f.step() == job.step) now[f.window_index()] = f.frame_id();
          return true;
        });
    if (!s.ok()) error = std::string(s.message());
    if (now.size() > frames.size()) last_growth = Clock::now();
    frames = std::move(now);
    if (static_cast<int>(frames.size()) >= sim::kWindowFrames) break;
    if (!frames.empty() && Clock::now() - last_growth > std::chrono::milliseconds(options_.quiet_ms)) break;
    if (Clock::now() > give_up) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(options_.poll_ms));
  }
  if (frames.empty()) {
    log_(Fields({{"event", "labels_not_stored"}, {"episode_id", job.episode_id}, {"step", job.step},
                 {"error", error.empty() ? "no frame of the window reached the store" : error}}));
    return;
  }
  // The window's first frame as the store holds it: the image the labeler will send.
  if (!frames.count(0)) {
    log_(Fields({{"event", "window_not_answerable"}, {"episode_id", job.episode_id}, {"step", job.step},
                 {"error", "the window's first frame did not reach the store"}}));
    return;
  }
  v1::GetFrameRequest get;
  get.set_frame_id(frames.at(0));
  auto first = services::Call("store.GetFrame", options_.deadline_ms, *store_, &v1::StoreService::StubInterface::GetFrame, get);
  if (!first.ok()) {
    log_(Fields({{"event", "window_not_answerable"}, {"episode_id", job.episode_id}, {"step", job.step},
                 {"error", std::string(first.status().message())}}));
    return;
  }
  const auto& names = cell_->task().concepts;
  std::vector<std::pair<std::string, int>> values;
  for (size_t k = 0; k < names.size(); ++k) values.emplace_back(names[k], static_cast<int>(job.labels[k]));
  vlm_endpoint_->Remember(util::Sha256Hex(first->frame().image()), std::move(values));
  {
    std::lock_guard<std::mutex> lock(mu_);
    labeled_frames_ += static_cast<int64_t>(frames.size());
    ++labeled_windows_;
  }
  nlohmann::json j = {{"event", "window_answer_ready"}, {"episode_id", job.episode_id}, {"step", job.step},
                      {"frames", frames.size()}, {"model", sim::AnnotatorOptions{}.id}};
  if (static_cast<int>(frames.size()) < sim::kWindowFrames || !frames.count(0))
    j["missing_frames"] = sim::kWindowFrames - static_cast<int>(frames.size());
  log_(Fields(j));
}

}  // namespace concepttree::simctl
