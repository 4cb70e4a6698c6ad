#include "tests/encoder/scenes.h"

#include <cmath>
#include <vector>

#include "common/image/image.h"
#include <opencv2/imgproc.hpp>

namespace concepttree::encoder::testing_scenes {

cv::Mat Render(const Scene& s) {
  cv::Mat rgb(720, 1280, CV_8UC3, cv::Scalar(225, 215, 195));          // wall
  cv::rectangle(rgb, cv::Rect(0, 500, 1280, 220), cv::Scalar(150, 110, 70), cv::FILLED);  // counter
  // Fridge body at x 300..520, y 80..500.
  const cv::Rect fridge(300, 80, 220, 420);
  if (s.fridge_open) {
    cv::rectangle(rgb, fridge, cv::Scalar(60, 65, 75), cv::FILLED);   // dark interior
    for (int y = 180; y < 500; y += 100) {
      cv::line(rgb, {305, y}, {515, y}, cv::Scalar(170, 175, 185), 6);  // shelves
    }
    cv::rectangle(rgb, cv::Rect(240, 70, 60, 440), cv::Scalar(235, 235, 240), cv::FILLED);  // door
  } else {
    cv::rectangle(rgb, fridge, cv::Scalar(235, 235, 240), cv::FILLED);
    cv::rectangle(rgb, cv::Rect(490, 200, 10, 120), cv::Scalar(90, 90, 95), cv::FILLED);  // handle
  }
  cv::circle(rgb, {s.fruit_x, 465}, 32, cv::Scalar(90, 160, 60), cv::FILLED);          // mango
  cv::circle(rgb, {s.fruit_x - 8, 455}, 8, cv::Scalar(130, 200, 100), cv::FILLED);     // highlight
  // Cup at x 760..820, y 400..490; liquid surface region near the top.
  cv::rectangle(rgb, cv::Rect(760, 400, 60, 90), cv::Scalar(240, 240, 240), cv::FILLED);
  cv::rectangle(rgb, cv::Rect(766, 410, 48, 30),
                s.cup_dark_liquid ? cv::Scalar(50, 30, 20) : cv::Scalar(205, 215, 228),
                cv::FILLED);
  if (s.light != 1.0f) rgb.convertTo(rgb, CV_8UC3, s.light);
  if (s.noise_seed != 0) {
    cv::RNG rng(s.noise_seed);
    cv::Mat noise(rgb.size(), CV_16SC3);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, s.noise_sigma);
    cv::Mat wide;
    rgb.convertTo(wide, CV_16SC3);
    wide += noise;
    wide.convertTo(rgb, CV_8UC3);  // saturating
  }
  return rgb;
}

cv::Mat RenderPreprocessed(const Scene& scene) {
  return image::Preprocess(Render(scene)).value().image;
}

double Distance(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0.0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) d += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(d);
}

double Cosine(const std::vector<float>& a, const std::vector<float>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    ab += a[i] * b[i];
    aa += a[i] * a[i];
    bb += b[i] * b[i];
  }
  return ab / std::sqrt(aa * bb);
}

}  // namespace concepttree::encoder::testing_scenes
