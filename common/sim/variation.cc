#include "common/sim/variation.h"

#include <algorithm>
#include <random>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/sim/scene.h"

namespace concepttree::sim {
namespace {

// Uniform in [lo, hi).
float U(std::mt19937_64& rng, float lo, float hi) { return std::uniform_real_distribution<float>(lo, hi)(rng); }
// Uniform in [lo, hi) with a random sign: the test split's "outside the training range".
float SignedU(std::mt19937_64& rng, float lo, float hi) {
  const float v = U(rng, lo, hi);
  return std::bernoulli_distribution(0.5)(rng) ? v : -v;
}

cv::Vec3b Jitter(std::mt19937_64& rng, cv::Vec3b c, int amount) {
  cv::Vec3b out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<uint8_t>(std::clamp(static_cast<int>(c[i]) + static_cast<int>(U(rng, -amount, amount)), 0, 255));
  return out;
}

cv::Vec3b CategoryColour(DistractorCategory c) {
  switch (c) {
    case DistractorCategory::kBlueBlock: return {40, 90, 200};
    case DistractorCategory::kSaltShaker: return {225, 225, 230};
    case DistractorCategory::kPottedPlant: return {185, 95, 60};  // terracotta pot
    case DistractorCategory::kTapeRoll: return {150, 150, 160};
    case DistractorCategory::kPurpleVase: return {120, 50, 150};
    case DistractorCategory::kTealTin: return {20, 140, 140};
    case DistractorCategory::kRubberDuck: return {235, 110, 170};  // a pink duck
    case DistractorCategory::kBookStack: return {110, 70, 45};
  }
  return {128, 128, 128};
}

}  // namespace

std::string_view SplitName(Split split) { return split == Split::kTrain ? "train" : "test"; }

absl::StatusOr<Split> ParseSplit(std::string_view name) {
  if (name == "train") return Split::kTrain;
  if (name == "test") return Split::kTest;
  return absl::InvalidArgumentError(absl::StrCat("unknown split '", std::string(name), "' (use train or test)"));
}

std::string_view DistractorName(DistractorCategory c) {
  switch (c) {
    case DistractorCategory::kBlueBlock: return "blue_block";
    case DistractorCategory::kSaltShaker: return "salt_shaker";
    case DistractorCategory::kPottedPlant: return "potted_plant";
    case DistractorCategory::kTapeRoll: return "tape_roll";
    case DistractorCategory::kPurpleVase: return "purple_vase";
    case DistractorCategory::kTealTin: return "teal_tin";
    case DistractorCategory::kRubberDuck: return "rubber_duck";
    case DistractorCategory::kBookStack: return "book_stack";
  }
  return "?";
}

Variation NeutralVariation(TaskId) {
  Variation v;
  v.camera_shake = 0.f;
  v.noise_sigma = 0.f;
  v.placement.assign(kNumItemKinds, cv::Point2f(0, 0));
  return v;
}

Variation SampleVariation(TaskId task, Split split, uint64_t seed) {
  // A distinct stream per (task, split, seed): the split and task are mixed into the seed.
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(task),
                    static_cast<uint32_t>(split), 0x51u};
  std::mt19937_64 rng(seq);
  Variation v;
  v.split = split;
  v.seed = seed;
  const bool test = split == Split::kTest;

  // Lighting: training gains in [0.9, 1.1]; test gains below or above that band.
  Lighting& l = v.lighting;
  if (!test) {
    l.gain = U(rng, 0.9f, 1.1f);
    l.bias = U(rng, -8.f, 8.f);
    l.temperature = U(rng, -0.08f, 0.08f);
    l.direction = U(rng, -0.35f, 0.35f);
  } else {
    l.gain = std::bernoulli_distribution(0.5)(rng) ? U(rng, 0.72f, 0.86f) : U(rng, 1.12f, 1.24f);
    l.bias = SignedU(rng, 6.f, 16.f);
    l.temperature = SignedU(rng, 0.1f, 0.2f);
    l.direction = SignedU(rng, 0.4f, 0.8f);
  }

  // Camera: a small shift per episode, a pixel of shake per frame.
  if (!test) {
    v.camera_shift = {U(rng, -5.f, 5.f), U(rng, -4.f, 4.f)};
    v.camera_shake = U(rng, 0.2f, 0.8f);
    v.noise_sigma = U(rng, 1.5f, 4.f);
    v.blur_sigma = std::max(0.f, U(rng, -0.3f, 0.8f));
  } else {
    v.camera_shift = {SignedU(rng, 5.f, 10.f), SignedU(rng, 3.f, 7.f)};
    v.camera_shake = U(rng, 0.6f, 1.2f);
    v.noise_sigma = U(rng, 3.5f, 7.f);
    v.blur_sigma = U(rng, 0.6f, 1.2f);
  }

  // Placement of the task objects on the counter: training jitters each object within
  // +-12 px (x) / +-5 px (y) of its nominal spot; the test split moves the whole
  // arrangement 14..24 px to one side (keeping the spacing) plus +-2 px per object.
  v.placement.assign(kNumItemKinds, cv::Point2f(0, 0));
  const cv::Point2f group = test ? cv::Point2f(SignedU(rng, 14.f, 24.f), U(rng, -6.f, 6.f)) : cv::Point2f(0, 0);
  for (int k = 0; k < kNumItemKinds; ++k) {
    if (!test) {
      v.placement[k] = {U(rng, -12.f, 12.f), U(rng, -5.f, 5.f)};
    } else {
      v.placement[k] = group + cv::Point2f(U(rng, -2.f, 2.f), U(rng, -2.f, 2.f));
    }
  }

  v.elongated_red_style = static_cast<int>(std::uniform_int_distribution<int>(0, 1)(rng)) + (test ? 2 : 0);
  v.elongated_yellow_style = static_cast<int>(std::uniform_int_distribution<int>(0, 1)(rng)) + (test ? 2 : 0);

  // Distractors: 1-2 of the training categories, or 2-3 of the test categories, at the
  // split's spots.
  std::vector<cv::Point2f> spots = DistractorSpots(task, split);
  std::shuffle(spots.begin(), spots.end(), rng);
  const int n = test ? std::uniform_int_distribution<int>(2, 3)(rng) : std::uniform_int_distribution<int>(1, 2)(rng);
  std::vector<int> cats = test ? std::vector<int>{4, 5, 6, 7} : std::vector<int>{0, 1, 2, 3};
  std::shuffle(cats.begin(), cats.end(), rng);
  for (int i = 0; i < n && i < static_cast<int>(spots.size()); ++i) {
    Distractor d;
    d.category = static_cast<DistractorCategory>(cats[i]);
    d.colour = Jitter(rng, CategoryColour(d.category), 18);
    d.base = spots[i] + cv::Point2f(U(rng, -6.f, 6.f), U(rng, -3.f, 3.f));
    v.distractors.push_back(d);
  }
  return v;
}

}  // namespace concepttree::sim
