// The experiment's data for one task: training episodes (every kept frame encoded once,
// with the simulated VLM's labels and the simulated similarity scores) and held-out test
// episodes (only the decision frames, encoded once), all in memory.
//
//   ASSIGN_OR_RETURN(auto enc, encoder::CreateEncoder({}));          // classic, 512-d
//   DataOptions opt;                                                    // 5 train episodes,
//   ASSIGN_OR_RETURN(TaskData d, CollectTaskData(sim::GetTask("heat-bread"), *enc, opt));
//   d.train_features.row(i);       // frame i of the stacked training frames
//   d.test[e].steps[k].row;        // row of test_features: the decision frame before step k
//
// Frames are rendered by the simulator (common/sim) exactly as GenerateEpisode renders them:
// frame f of the window of step k is the scene pose WindowPose(before, skill, after, f) drawn
// with frame key first_frame + f, centre-cropped and resized to 256x256. Only the kept frames
// are drawn (frame_stride > 1 keeps frames 0, s, 2s, ... of each window), so a subsampled run
// costs less. Test episodes follow the paper's protocol (App. H): the expert sequence is
// executed whatever the policy predicts, so the decision frame of step k is frame 0 of window
// k of the test episode generated with the expert sequence; only those frames are drawn.
//
// Seeds: training episode e uses simulator seed train_seed_base + e on Split::kTrain, test
// episode e uses test_seed_base + e on Split::kTest. The episodes are the same for every
// experiment seed (the experiment seed drives only the learners), as in the paper, where 5
// recorded episodes were trained on with 5 seeds.
//
// Thread-safety: CollectTaskData is reentrant; it uses `threads` worker threads for
// rendering and encoding (the encoder must allow concurrent Encode calls, as both
// encoders do).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "absl/status/statusor.h"
#include "common/encoder/encoder.h"
#include "common/image/augment.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"

namespace concepttree::experiment {

// One skill window of a training episode: rows [row_begin, row_begin + rows) of the stacked
// training matrices.
struct WindowRef {
  int step = 0;
  std::string skill;
  int skill_class = 0;  // index into TaskData::classes
  int row_begin = 0;
  int rows = 0;
};

struct TrainEpisodeRef {
  uint64_t sim_seed = 0;
  std::vector<WindowRef> windows;
};

struct TestStep {
  int row = 0;                  // row of TaskData::test_features
  std::string expected;         // the expert skill
  int expected_class = -1;      // index into TaskData::classes (-1: never seen in training)
  std::vector<uint8_t> truth;   // concept ground truth at the decision frame
};

struct TestEpisode {
  uint64_t sim_seed = 0;
  std::vector<TestStep> steps;
};

struct TaskData {
  const sim::TaskSpec* task = nullptr;
  std::vector<std::string> classes;  // distinct training skills, sorted (the tree's order)
  int feature_dim = 0;

  // Training frames, stacked episode by episode, window by window.
  Eigen::MatrixXd train_features;    // N x d
  Eigen::MatrixXd train_labels;      // N x M, the simulated VLM's 0/1 labels (frame 0's, copied)
  Eigen::MatrixXd train_similarity;  // N x M, simulated CLIP-like similarity scores
  std::vector<int> train_class;      // N, index into classes
  std::vector<TrainEpisodeRef> train;
  // Augmented copies of training frames (DataOptions::augment_copies), for the concept layer
  // only: features A x d and the training row each copies (its labels, skill and targets).
  Eigen::MatrixXd train_aug_features;
  std::vector<int> train_aug_source;

  Eigen::MatrixXd test_features;     // S x d, decision frames
  std::vector<TestEpisode> test;
  // The decision frames themselves (256x256 RGB, row order), with DataOptions::keep_test_images.
  std::vector<cv::Mat> test_images;

  int frame_stride = 1;
  int frames_per_window = 0;         // kept frames per training window
  // Over all 50 frames of every training window: the share whose true concept vector
  // differs from frame 0's (what copying frame 0's label gets wrong), and the share of the
  // VLM's frame-0 labels (window x concept) that disagree with the truth.
  double window_drift = 0;
  double label_error = 0;
  int64_t cache_hits = 0, cache_misses = 0;  // DataOptions::feature_cache_dir
  double render_seconds = 0;         // summed over workers
  double encode_seconds = 0;
  double wall_seconds = 0;

  int num_concepts() const { return task->num_concepts(); }
  // S x M ground truth of the concepts at the test decision frames (0/1).
  Eigen::MatrixXd TestTruth() const;
  int num_train_frames() const { return static_cast<int>(train_features.rows()); }
  int num_test_steps() const { return static_cast<int>(test_features.rows()); }
};

struct DataOptions {
  int train_episodes = 5;
  int test_episodes = 0;   // 0: the paper's count for the task (10 / 10 / 10 / 5)
  int frame_stride = 1;    // keep every frame_stride-th frame of each training window
  // Training frames per skill window: the first window_frames of its 50 (the paper keeps 50;
  // fewer is the "window length" diagnostic: less of the skill's motion, fewer frames whose
  // scene has drifted from the frame-0 label).
  int window_frames = 50;
  uint64_t train_seed_base = 0;
  uint64_t test_seed_base = 0;
  // The paper's protocol tests under unseen variation (Split::kTest). Split::kTrain gives
  // held-out episodes of the training distribution instead (a diagnostic; use seeds the
  // training episodes do not use, e.g. test_seed_base = 1000).
  sim::Split test_split = sim::Split::kTest;
  int threads = 1;
  // Photometric + shift augmentation (image/augment.h): this many jittered copies of every
  // kept training frame are encoded as extra concept-layer training rows (0 = none).
  int augment_copies = 0;
  image::AugmentOptions augment;
  // Encoded features are looked up in and added to this cache directory (feature_cache.h),
  // keyed by encoder version and frame content; empty = no cache.
  std::string feature_cache_dir;
  // Keep the test decision frames (TaskData::test_images), for methods that read pixels (the
  // VLM policy).
  bool keep_test_images = false;
  // After every encoded frame batch: (frames encoded so far, frames in total).
  std::function<void(int, int)> on_frames;
};

// Frames (training and test) CollectTaskData will encode for these options.
int FramesToEncode(const sim::TaskSpec& task, const DataOptions& options);

absl::StatusOr<TaskData> CollectTaskData(const sim::TaskSpec& task, const encoder::Encoder& encoder,
                                         const DataOptions& options);

// Indices kept from a window of `length` frames with this stride (always frame 0).
std::vector<int> KeptFrames(int length, int stride);

}  // namespace concepttree::experiment
