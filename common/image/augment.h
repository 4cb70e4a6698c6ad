// Photometric and geometric training augmentation of a model-input frame: the generic
// colour jitter and small translation of image-classifier training (as torchvision's
// ColorJitter(brightness, contrast, saturation) and a padded random shift), with no
// knowledge of what the image shows. Used to teach the concept layer that lighting, white
// balance and a few pixels of camera offset do not change a concept.
//
//   image::AugmentOptions opt;                        // brightness/contrast/saturation ±0.4, shift ±8 px
//   cv::Mat jittered = image::Augment(rgb, opt, seed); // same size and type as rgb
//
// Deterministic in (image, options, seed). Thread-safety: a pure function.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

namespace concepttree::image {

struct AugmentOptions {
  float brightness = 0.4f;  // factor drawn from [1 - b, 1 + b]
  float contrast = 0.4f;    // blend with the mean grey level, factor from [1 - c, 1 + c]
  float saturation = 0.4f;  // blend with the grey image, factor from [1 - s, 1 + s]
  float channel_gain = 0.1f;  // per-channel gain from [1 - g, 1 + g] (white balance)
  int max_shift_px = 8;     // translation in x and y from [-m, m], borders replicated
};

// `rgb` must be CV_8UC3; the result has the same size and type.
cv::Mat Augment(const cv::Mat& rgb, const AugmentOptions& options, uint64_t seed);

}  // namespace concepttree::image
