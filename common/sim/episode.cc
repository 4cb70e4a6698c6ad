#include "common/sim/episode.h"

#include <algorithm>
#include <thread>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::sim {
namespace {

// Annotator streams differ from the variation's stream of the same seed.
constexpr uint64_t kClipSalt = 0x636C697000000000ull;

}  // namespace

int Episode::num_frames() const {
  int n = 0;
  for (const auto& w : windows) n += w.num_frames();
  return n;
}

absl::StatusOr<cv::Mat> PreprocessSquare(const cv::Mat& centre_square, int side) {
  RETURN_IF_ERROR(image::ValidateRgb8(centre_square, "centre square"));
  if (centre_square.cols != centre_square.rows)
    return absl::InvalidArgumentError(
        absl::StrCat("PreprocessSquare needs a square image, got ", centre_square.cols, "x", centre_square.rows));
  return image::ResizeSquare(centre_square, side);
}

Kitchen::Kitchen(const TaskSpec& task, Split split, uint64_t seed, const EpisodeOptions& options)
    : task_(&task),
      options_(options),
      model_(task.task_id, SampleVariation(task.task_id, split, seed)),
      renderer_(model_.layout(), model_.variation()),
      vlm_(task, seed ^ kVlmSeedSalt, options.annotator),
      sim_(task, seed ^ kClipSalt, options.similarity_options),
      state_(State::Initial(task.task_id)) {}

absl::StatusOr<std::unique_ptr<Kitchen>> Kitchen::Create(std::string_view task, Split split, uint64_t seed,
                                                         const EpisodeOptions& options) {
  ASSIGN_OR_RETURN(const TaskSpec* spec, FindTask(task));
  if (options.frames == FrameStorage::kCropped && options.output_side <= 0)
    return absl::InvalidArgumentError(absl::StrCat("output_side must be positive, got ", options.output_side));
  return std::unique_ptr<Kitchen>(new Kitchen(*spec, split, seed, options));
}

cv::Mat Kitchen::Observe() const {
  return renderer_.Render(model_.RestPose(state_), static_cast<uint64_t>(frames_done()));
}

ConceptTruth Kitchen::Truth() const { return EvaluateConcepts(model_.layout(), model_.RestPose(state_)); }

absl::StatusOr<SkillWindow> Kitchen::Execute(std::string_view skill) {
  auto next = state_.Apply(skill);
  if (!next.ok())
    return absl::Status(next.status().code(),
                        absl::StrCat("step ", steps_done_ + 1, " of ", task_->id, ": ", next.status().message()));
  SkillWindow w;
  w.step = steps_done_;
  w.skill = std::string(skill);
  w.first_frame = frames_done();
  w.length = kWindowFrames;
  std::vector<ScenePose> poses;
  poses.reserve(kWindowFrames);
  for (int f = 0; f < kWindowFrames; ++f) poses.push_back(model_.WindowPose(state_, skill, *next, f));
  w.truth.reserve(kWindowFrames);
  for (int f = 0; f < kWindowFrames; ++f) {
    w.truth.push_back(EvaluateConcepts(model_.layout(), poses[f]));
    if (options_.similarity) w.similarity.push_back(sim_.Score(w.truth.back(), static_cast<uint64_t>(w.first_frame + f)));
  }
  if (options_.frames != FrameStorage::kNone) {
    // Frames are independent (the renderer is const): render them on a few threads.
    w.frames.assign(kWindowFrames, cv::Mat());
    auto render = [&](int f) {
      const uint64_t key = static_cast<uint64_t>(w.first_frame + f);
      if (options_.frames == FrameStorage::kFull) {
        w.frames[f] = renderer_.Render(poses[f], key);
        return;
      }
      w.frames[f] = renderer_.RenderModelInput(poses[f], key, options_.output_side);
    };
    int threads = options_.threads > 0 ? options_.threads : static_cast<int>(std::thread::hardware_concurrency());
    threads = std::clamp(threads, 1, 8);
    if (threads == 1) {
      for (int f = 0; f < kWindowFrames; ++f) render(f);
    } else {
      std::vector<std::thread> pool;
      for (int t = 0; t < threads; ++t)
        pool.emplace_back([&, t] {
          for (int f = t; f < kWindowFrames; f += threads) render(f);
        });
      for (auto& th : pool) th.join();
    }
  }
  if (options_.labels) {
    // The VLM sees only the first frame of the window; its answer labels all 50.
    const std::vector<uint8_t> y = vlm_.Label(w.truth.front(), static_cast<uint64_t>(w.first_frame));
    w.labels.assign(kWindowFrames, y);
  }
  state_ = *std::move(next);
  ++steps_done_;
  return w;
}

void Kitchen::Reset() {
  state_ = State::Initial(task_->task_id);
  steps_done_ = 0;
}

absl::StatusOr<Episode> GenerateEpisode(std::string_view task, Split split, uint64_t seed, const EpisodeOptions& options) {
  ASSIGN_OR_RETURN(std::unique_ptr<Kitchen> kitchen, Kitchen::Create(task, split, seed, options));
  const TaskSpec& spec = kitchen->task();
  Episode ep;
  ep.task = spec.id;
  ep.split = split;
  ep.seed = seed;
  ep.concepts = spec.concepts;
  ep.storage = options.frames;
  ep.crop = image::CropRect{kCropX0, 0, kFrameHeight};
  if (options.frames == FrameStorage::kCropped) ep.frame_width = ep.frame_height = options.output_side;
  if (options.frames == FrameStorage::kFull) ep.frame_width = kFrameWidth, ep.frame_height = kFrameHeight;
  ep.variation = kitchen->model().variation();
  if (options.labels) {
    AnnotatorInfo a;
    a.id = kitchen->annotator().id();
    a.seed = kitchen->annotator().seed();
    a.uncertain_miss = kitchen->annotator().uncertain_miss() * options.annotator.rate_scale;
    a.rates = kitchen->annotator().rates();
    ep.annotator = a;
  }
  if (options.similarity) ep.similarity = SimilarityInfo{kitchen->similarity().id(), kitchen->similarity().seed(), options.similarity_options};
  const std::vector<std::string>& skills = options.skills.empty() ? spec.expert_sequence : options.skills;
  ep.windows.reserve(skills.size());
  for (const std::string& skill : skills) {
    ASSIGN_OR_RETURN(SkillWindow w, kitchen->Execute(skill));
    ep.windows.push_back(std::move(w));
  }
  ep.final_state = kitchen->state().DebugString();
  ep.goal_reached = kitchen->goal_reached();
  return ep;
}

}  // namespace concepttree::sim
