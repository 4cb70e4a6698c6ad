// Test helper: a crude 1280x720 side-camera "kitchen" frame drawn with
// OpenCV primitives, with the cues the concept sets depend on (a fridge door
// open or closed, a coloured fruit at a counter position, a cup with dark or
// clear liquid), plus seeded camera noise. Not the product simulator: just
// enough structure to check that encoders keep these cues apart.
//
// Usage:
//   cv::Mat frame = testing_scenes::Render({.fridge_open = true, .noise_seed = 3});
//
// Thread-safety: pure function.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace concepttree::encoder::testing_scenes {

struct Scene {
  bool fridge_open = false;
  int fruit_x = 600;           // centre of the green fruit on the counter
  bool cup_dark_liquid = false;
  float light = 1.0f;          // global illumination gain
  uint64_t noise_seed = 0;     // 0 = no noise
  double noise_sigma = 5.0;
};

// 1280x720 CV_8UC3 RGB.
cv::Mat Render(const Scene& scene);

// Render + centre crop + resize to 256x256 (the encoders' input).
cv::Mat RenderPreprocessed(const Scene& scene);

// Euclidean distance between two equally long vectors.
double Distance(const std::vector<float>& a, const std::vector<float>& b);
double Cosine(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace concepttree::encoder::testing_scenes
