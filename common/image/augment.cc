#include "common/image/augment.h"

#include <algorithm>
#include <random>

#include <opencv2/imgproc.hpp>

namespace concepttree::image {

cv::Mat Augment(const cv::Mat& rgb, const AugmentOptions& o, uint64_t seed) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x41554721ull);
  auto uniform = [&](float lo, float hi) {
    return lo + (hi - lo) * static_cast<float>(static_cast<double>(rng() >> 11) * 0x1.0p-53);
  };
  const float brightness = uniform(1 - o.brightness, 1 + o.brightness);
  const float contrast = uniform(1 - o.contrast, 1 + o.contrast);
  const float saturation = uniform(1 - o.saturation, 1 + o.saturation);
  float gain[3];
  for (float& g : gain) g = uniform(1 - o.channel_gain, 1 + o.channel_gain);
  const int dx = o.max_shift_px > 0 ? static_cast<int>(rng() % (2 * o.max_shift_px + 1)) - o.max_shift_px : 0;
  const int dy = o.max_shift_px > 0 ? static_cast<int>(rng() % (2 * o.max_shift_px + 1)) - o.max_shift_px : 0;

  cv::Mat f;
  rgb.convertTo(f, CV_32FC3, brightness);
  // Contrast: blend with the mean grey level; saturation: blend with the per-pixel grey.
  cv::Mat grey;
  cv::cvtColor(f, grey, cv::COLOR_RGB2GRAY);
  const float mean_grey = static_cast<float>(cv::mean(grey)[0]);
  for (int y = 0; y < f.rows; ++y) {
    auto* p = f.ptr<cv::Vec3f>(y);
    const float* g = grey.ptr<float>(y);
    for (int x = 0; x < f.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        float v = g[x] + saturation * (p[x][c] - g[x]);
        v = mean_grey + contrast * (v - mean_grey);
        p[x][c] = v * gain[c];
      }
  }
  cv::Mat out;
  f.convertTo(out, CV_8UC3);  // saturating
  if (dx != 0 || dy != 0) {
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
    cv::Mat moved;
    cv::warpAffine(out, moved, shift, out.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
    out = moved;
  }
  return out;
}

}  // namespace concepttree::image
