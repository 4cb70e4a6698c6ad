// Episodes of the simulated kitchen: skill windows of 50 frames at 10 Hz, each with its
// frames, per-frame concept ground truth, the simulated VLM's labels (frame 0 labelled,
// copied to the other 49, paper App. A.2) and simulated similarity scores.
//
// In memory, for the experiment runner:
//   ASSIGN_OR_RETURN(Episode ep, GenerateEpisode("heat-bread", Split::kTrain, /*seed=*/0));
//   for (const SkillWindow& w : ep.windows)
//     for (int f = 0; f < w.num_frames(); ++f) Use(w.frames[f], w.labels[f], w.skill);
//
// Live, for a simulated robot controller (one decision at a time, any skill, with the
// paper's protocol of executing the expected skill after a wrong prediction):
//   ASSIGN_OR_RETURN(auto kitchen, Kitchen::Create("cola", Split::kTest, 4));
//   cv::Mat frame = kitchen->Observe();                        // 1280x720 decision frame
//   ASSIGN_OR_RETURN(SkillWindow w, kitchen->Execute("open(fridge)"));
//   // FailedPrecondition (state unchanged) when the skill cannot run now.
//
// Frame i of an episode is rendered with frame key i (noise, camera shake); the decision
// frame before step k is frame 50k, which is also frame 0 of window k.
//
// Thread-safety: GenerateEpisode is reentrant. A Kitchen is not thread-safe (Execute
// mutates it); its const methods may run concurrently with each other.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image/image.h"
#include "common/recording/episode_dir.h"
#include "common/sim/annotator.h"
#include "common/sim/concepts.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include <opencv2/core.hpp>

namespace concepttree::sim {

// What pixels an episode keeps (the episode format's own words): kCropped, the pipeline's
// input (the centre 720x720 square resized to output_side, 256); kFull, the raw 1280x720
// side-camera frame; kNone, no pixels (labels and truth only).
using FrameStorage = recording::FrameStorage;
using recording::FrameStorageName;  // "crop", "full", "none"

struct SkillWindow {
  int step = 0;         // 0-based position in the episode
  std::string skill;
  int first_frame = 0;  // episode frame index of the window's frame 0
  int length = 0;       // number of frames (kWindowFrames for simulated windows)
  std::vector<cv::Mat> frames;                   // per frame (empty with FrameStorage::kNone)
  std::vector<ConceptTruth> truth;               // per frame (empty for recorded episodes)
  std::vector<std::vector<uint8_t>> labels;      // per frame: frame 0's VLM labels, copied
  std::vector<std::vector<float>> similarity;    // per frame, simulated (may be empty)
  int num_frames() const { return length; }
};

struct AnnotatorInfo {
  std::string id;                  // "sim-vlm-v1"
  std::string kind = "simulated";  // "simulated" or, for imported labels, e.g. "gpt-5.1"
  uint64_t seed = 0;
  double uncertain_miss = 0.0;
  std::vector<ConceptRates> rates;  // per concept (empty when unknown)
  std::string labelled_frames = "first_frame_of_window";
};

struct SimilarityInfo {
  std::string id;
  uint64_t seed = 0;
  SimilarityOptions options;
};

using Provenance = recording::Provenance;  // source, generator, generator_version, note

struct Episode {
  std::string task;  // task id
  Split split = Split::kTrain;
  uint64_t seed = 0;
  std::vector<std::string> concepts;  // the task's concept set (the label order)
  FrameStorage storage = FrameStorage::kCropped;
  image::CropRect crop{kCropX0, 0, kFrameHeight};  // of the source frame
  int frame_width = 0, frame_height = 0;           // of the stored frames
  std::optional<Variation> variation;              // simulated episodes
  std::optional<AnnotatorInfo> annotator;          // when labels are present
  std::optional<SimilarityInfo> similarity;        // when similarity scores are present
  Provenance provenance;
  std::string final_state;  // State::DebugString() after the last skill (simulated)
  bool goal_reached = false;
  std::vector<SkillWindow> windows;

  int num_frames() const;
  const TaskSpec& spec() const { return GetTask(task); }
};

struct EpisodeOptions {
  FrameStorage frames = FrameStorage::kCropped;
  int output_side = image::kFrameSide;  // kCropped: side of the square frames
  std::vector<std::string> skills = {}; // empty: the task's expert sequence
  int threads = 0;                      // frames rendered in parallel; 0: one per core (max 8)
  bool labels = true;                   // run the simulated VLM annotator
  bool similarity = true;               // run the simulated similarity annotator
  AnnotatorOptions annotator = {};
  SimilarityOptions similarity_options = {};
};

// A whole episode in memory. Errors: unknown task (NotFound), a skill outside the library
// (InvalidArgument) or one whose preconditions fail (FailedPrecondition, naming the step).
absl::StatusOr<Episode> GenerateEpisode(std::string_view task, Split split, uint64_t seed,
                                        const EpisodeOptions& options = {});

// The centre-square crop resized to `side`, as image::Preprocess does for a full frame.
absl::StatusOr<cv::Mat> PreprocessSquare(const cv::Mat& centre_square, int side = image::kFrameSide);

class Kitchen {
 public:
  static absl::StatusOr<std::unique_ptr<Kitchen>> Create(std::string_view task, Split split, uint64_t seed,
                                                         const EpisodeOptions& options = {});

  const TaskSpec& task() const { return *task_; }
  const State& state() const { return state_; }
  const SceneModel& model() const { return model_; }
  const Renderer& renderer() const { return renderer_; }
  const SimulatedVlmAnnotator& annotator() const { return vlm_; }
  const SimulatedSimilarityAnnotator& similarity() const { return sim_; }
  int steps_done() const { return steps_done_; }
  int frames_done() const { return steps_done_ * kWindowFrames; }
  bool goal_reached() const { return state_.IsGoal(); }

  // The decision frame now (arm at its observation pose), 1280x720 RGB.
  cv::Mat Observe() const;
  ConceptTruth Truth() const;
  // Runs `skill`: renders its 50-frame window with the storage of the options, labels
  // frame 0 and copies the labels, and advances the state. On error the kitchen is
  // unchanged.
  absl::StatusOr<SkillWindow> Execute(std::string_view skill);
  // Back to the initial state (same variation).
  void Reset();

 private:
  Kitchen(const TaskSpec& task, Split split, uint64_t seed, const EpisodeOptions& options);

  const TaskSpec* task_;
  EpisodeOptions options_;
  SceneModel model_;
  Renderer renderer_;
  SimulatedVlmAnnotator vlm_;
  SimulatedSimilarityAnnotator sim_;
  State state_;
  int steps_done_ = 0;
};

}  // namespace concepttree::sim
