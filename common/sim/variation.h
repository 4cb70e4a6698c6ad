// Per-episode visual variation, drawn from a seed: lighting (gain, bias, colour
// temperature, light direction), placement jitter of the task objects, camera shift and
// shake, sensor noise and blur, task-irrelevant distractor objects. The test split draws
// from ranges and categories the training split never uses (the paper evaluates under
// "variations in task-irrelevant object categories, object locations, and lighting").
//
//   Variation v = SampleVariation(TaskId::kCola, Split::kTest, /*seed=*/7);
//   // v.distractors[i].category >= kNumTrainDistractorCategories on the test split
//
// Thread-safety: value types and pure functions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/sim/task.h"
#include <opencv2/core.hpp>

namespace concepttree::sim {

enum class Split { kTrain, kTest };
std::string_view SplitName(Split split);                  // "train" / "test"
absl::StatusOr<Split> ParseSplit(std::string_view name);  // InvalidArgument otherwise

struct Lighting {
  float gain = 1.f;         // multiplies every channel
  float bias = 0.f;         // added, in grey levels
  float temperature = 0.f;  // > 0 warmer (more red, less blue), < 0 cooler
  float direction = 0.f;    // horizontal light direction in [-1, 1]; > 0: light from the right
};

// Task-irrelevant objects. Categories 0..3 appear in training episodes, 4..7 only in test
// episodes (other shapes and colours).
enum class DistractorCategory : uint8_t {
  kBlueBlock, kSaltShaker, kPottedPlant, kTapeRoll,              // train
  kPurpleVase, kTealTin, kRubberDuck, kBookStack,                // test
};
inline constexpr int kNumTrainDistractorCategories = 4;
inline constexpr int kNumDistractorCategories = 8;
std::string_view DistractorName(DistractorCategory c);

struct Distractor {
  DistractorCategory category = DistractorCategory::kBlueBlock;
  cv::Vec3b colour{0, 0, 0};  // RGB main colour, jittered within the category's hue
  cv::Point2f base;           // bottom centre on the counter, image pixels
};

struct Variation {
  Split split = Split::kTrain;
  uint64_t seed = 0;
  Lighting lighting;
  cv::Point2f camera_shift{0.f, 0.f};  // whole-frame shift in pixels
  float camera_shake = 0.5f;           // per-frame jitter amplitude, pixels
  float noise_sigma = 3.f;             // Gaussian sensor noise, grey levels
  float blur_sigma = 0.f;              // Gaussian blur sigma in pixels; < 0.3 means none
  // Offset of each task object's resting place on the counter, indexed by ItemKind
  // (scene.h); the same offset applies wherever the object rests on the counter.
  std::vector<cv::Point2f> placement;
  // Fruits-Snacks: shape of the elongated red / yellow objects (0, 1 train; 2, 3 test).
  int elongated_red_style = 0;
  int elongated_yellow_style = 0;
  std::vector<Distractor> distractors;
};

// Deterministic for (task, split, seed).
Variation SampleVariation(TaskId task, Split split, uint64_t seed);

// A variation with every random quantity at its neutral value (no jitter, no noise, no
// distractors): for tests and documentation figures.
Variation NeutralVariation(TaskId task);

}  // namespace concepttree::sim
