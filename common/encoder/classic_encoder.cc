#include "common/encoder/classic_encoder.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "common/image/image.h"
#include "common/util/status_macros.h"
#include <opencv2/imgproc.hpp>

namespace concepttree::encoder {
namespace {

constexpr int kWorkSide = 128;   // working resolution of all blocks
constexpr int kCoarseGrid = 4;   // colour + gradient cells: 32x32 px
constexpr int kFineGrid = 8;     // luminance + texture cells: 16x16 px
constexpr int kHueBins = 12;     // 30 degrees apart, centred on 0 (red)
constexpr int kValueBins = 4;    // achromatic: black, dark, light, white
constexpr int kColourBins = kHueBins + kValueBins;
constexpr int kOrientationBins = 8;  // unsigned, 22.5 degrees apart

constexpr int kColourDims = kCoarseGrid * kCoarseGrid * kColourBins;           // 256
constexpr int kLuminanceDims = kFineGrid * kFineGrid;                          // 64
constexpr int kGradientDims = kCoarseGrid * kCoarseGrid * kOrientationBins;    // 128
constexpr int kTextureDims = kFineGrid * kFineGrid;                            // 64
static_assert(kColourDims + kLuminanceDims + kGradientDims + kTextureDims == kClassicDim);

constexpr int kColourOffset = 0;
constexpr int kLuminanceOffset = kColourOffset + kColourDims;
constexpr int kGradientOffset = kLuminanceOffset + kLuminanceDims;
constexpr int kTextureOffset = kGradientOffset + kGradientDims;

// Relative weights of the blocks in the final vector. Colour and gradient
// blocks have unit norm; luminance and texture are bounded by 1 and are
// typically ~0.3 and ~0.15, hence the larger texture weight.
constexpr float kColourWeight = 1.0f;
constexpr float kLuminanceWeight = 1.0f;
constexpr float kGradientWeight = 1.0f;
constexpr float kTextureWeight = 2.0f;

float Ramp(float x, float lo, float hi) {
  return std::clamp((x - lo) / (hi - lo), 0.0f, 1.0f);
}

// Colour block: per 32x32 cell, a saturation-weighted split of each pixel
// between soft hue bins (chromatic part) and soft value bins (achromatic
// part), as fractions of the cell's pixels, square-rooted (Hellinger), so
// each cell has unit norm and small regions (a dark liquid, a small box)
// still move the vector.
void ColourBlock(const cv::Mat& rgb128, float* out) {
  cv::Mat hsv;
  cv::cvtColor(rgb128, hsv, cv::COLOR_RGB2HSV);  // H in [0,180), S, V in [0,255]
  constexpr int kCell = kWorkSide / kCoarseGrid;
  std::fill(out, out + kColourDims, 0.0f);
  for (int y = 0; y < kWorkSide; ++y) {
    const auto* row = hsv.ptr<cv::Vec3b>(y);
    const int cy = y / kCell;
    for (int x = 0; x < kWorkSide; ++x) {
      const float hue_deg = 2.0f * row[x][0];
      const float s = row[x][1] * (1.0f / 255.0f);
      const float v = row[x][2] * (1.0f / 255.0f);
      // Hue is unreliable for unsaturated or very dark pixels.
      const float chroma = Ramp(s, 0.15f, 0.35f) * Ramp(v, 0.12f, 0.25f);
      float* cell = out + (cy * kCoarseGrid + x / kCell) * kColourBins;

      const float hpos = hue_deg / (360.0f / kHueBins);
      const int h0 = static_cast<int>(hpos) % kHueBins;
      const float hfrac = hpos - std::floor(hpos);
      cell[h0] += chroma * (1.0f - hfrac);
      cell[(h0 + 1) % kHueBins] += chroma * hfrac;

      // Value bins centred at 0.125, 0.375, 0.625, 0.875; clamped at the ends.
      const float vpos = std::clamp(v * kValueBins - 0.5f, 0.0f, kValueBins - 1.0f);
      const int v0 = std::min(static_cast<int>(vpos), kValueBins - 2);
      const float vfrac = vpos - v0;
      const float achroma = 1.0f - chroma;
      cell[kHueBins + v0] += achroma * (1.0f - vfrac);
      cell[kHueBins + v0 + 1] += achroma * vfrac;
    }
  }
  constexpr float kInvPixels = 1.0f / (kCell * kCell);
  // Each cell: fractions sum to 1 -> sqrt has unit norm -> block norm 4.
  for (int i = 0; i < kColourDims; ++i) {
    out[i] = std::sqrt(out[i] * kInvPixels) * (1.0f / kCoarseGrid);
  }
}

// Luminance and texture blocks: mean and standard deviation of L* over 16x16
// cells (INTER_AREA with an integer factor is an exact block mean).
void LuminanceAndTextureBlocks(const cv::Mat& lightness, float* luminance, float* texture) {
  cv::Mat mean, mean_sq;
  cv::resize(lightness, mean, cv::Size(kFineGrid, kFineGrid), 0, 0, cv::INTER_AREA);
  cv::resize(lightness.mul(lightness), mean_sq, cv::Size(kFineGrid, kFineGrid), 0, 0,
             cv::INTER_AREA);
  constexpr float kScale = 1.0f / kFineGrid;  // bounds each block's norm by 1
  for (int y = 0; y < kFineGrid; ++y) {
    for (int x = 0; x < kFineGrid; ++x) {
      const float m = mean.at<float>(y, x);
      const float var = std::max(mean_sq.at<float>(y, x) - m * m, 0.0f);
      luminance[y * kFineGrid + x] = std::clamp((m - 50.0f) / 50.0f, -1.0f, 1.0f) * kScale;
      texture[y * kFineGrid + x] = std::min(std::sqrt(var) / 50.0f, 1.0f) * kScale;
    }
  }
}

// Gradient block: HOG-like magnitude-weighted histograms of unsigned edge
// orientation per 32x32 cell, normalised by the image's total gradient
// magnitude (keeps *where* the edges are, independent of global contrast),
// then square-rooted: unit norm unless the image is flat (then all zero).
void GradientBlock(const cv::Mat& lightness, float* out) {
  cv::Mat dx, dy, magnitude, angle;
  cv::Sobel(lightness, dx, CV_32F, 1, 0, 3);
  cv::Sobel(lightness, dy, CV_32F, 0, 1, 3);
  cv::cartToPolar(dx, dy, magnitude, angle, /*angleInDegrees=*/true);
  constexpr int kCell = kWorkSide / kCoarseGrid;
  constexpr float kBinWidth = 180.0f / kOrientationBins;
  std::fill(out, out + kGradientDims, 0.0f);
  double total = 0.0;
  for (int y = 0; y < kWorkSide; ++y) {
    const float* mag = magnitude.ptr<float>(y);
    const float* ang = angle.ptr<float>(y);
    const int cy = y / kCell;
    for (int x = 0; x < kWorkSide; ++x) {
      const float m = mag[x];
      if (m <= 0.0f) continue;
      float a = ang[x];
      if (a >= 180.0f) a -= 180.0f;
      if (a >= 180.0f || a < 0.0f) a = 0.0f;  // cartToPolar may return 360
      const float pos = a / kBinWidth;
      const int b0 = static_cast<int>(pos) % kOrientationBins;
      const float frac = pos - std::floor(pos);
      float* cell = out + (cy * kCoarseGrid + x / kCell) * kOrientationBins;
      cell[b0] += m * (1.0f - frac);
      cell[(b0 + 1) % kOrientationBins] += m * frac;
      total += m;
    }
  }
  if (total < 1e-3) {
    std::fill(out, out + kGradientDims, 0.0f);
    return;
  }
  const float inv = static_cast<float>(1.0 / total);
  for (int i = 0; i < kGradientDims; ++i) out[i] = std::sqrt(out[i] * inv);
}

// Global illumination gain normalisation: scales the image so that the 98th
// percentile of max(R, G, B) becomes 235 (gain clamped to [0.5, 2]). The
// paper varies lighting at test time; a gain change otherwise moves the
// luminance and value features more than small cues (dark liquid) do.
void NormalizeGain(cv::Mat& rgb128) {
  int histogram[256] = {0};
  for (int y = 0; y < rgb128.rows; ++y) {
    const auto* row = rgb128.ptr<cv::Vec3b>(y);
    for (int x = 0; x < rgb128.cols; ++x) {
      ++histogram[std::max({row[x][0], row[x][1], row[x][2]})];
    }
  }
  const int target = static_cast<int>(0.98 * rgb128.total());
  int cumulative = 0;
  int p98 = 255;
  for (int v = 0; v < 256; ++v) {
    cumulative += histogram[v];
    if (cumulative >= target) {
      p98 = v;
      break;
    }
  }
  const double gain = std::clamp(235.0 / std::max(p98, 1), 0.5, 2.0);
  if (std::abs(gain - 1.0) > 1e-3) rgb128.convertTo(rgb128, CV_8UC3, gain);
}

// Grey-world white balance: scales each channel so that its mean equals the mean over the
// three channels (gain clamped to [0.5, 2]). A colour-temperature change of the lighting
// otherwise shifts every hue bin; the scene's average colour is assumed grey.
void BalanceWhite(cv::Mat& rgb128) {
  const cv::Scalar m = cv::mean(rgb128);
  const double grey = (m[0] + m[1] + m[2]) / 3.0;
  if (grey < 1.0) return;
  cv::Mat f;
  rgb128.convertTo(f, CV_32FC3);
  const cv::Scalar gain(std::clamp(grey / std::max(m[0], 1e-3), 0.5, 2.0),
                        std::clamp(grey / std::max(m[1], 1e-3), 0.5, 2.0),
                        std::clamp(grey / std::max(m[2], 1e-3), 0.5, 2.0));
  cv::multiply(f, gain, f);
  f.convertTo(rgb128, CV_8UC3);
}

}  // namespace

ClassicEncoder::ClassicEncoder()
    : id_(kClassicKind), version_(kClassicEncoderVersion) {}

absl::StatusOr<FeatureVector> ClassicEncoder::Encode(const cv::Mat& rgb) const {
  RETURN_IF_ERROR(image::ValidateRgb8(rgb, "classic encoder input"));
  // Two fixed stages so that a 256x256 frame and a larger one of the same
  // scene give (nearly) the same features.
  ASSIGN_OR_RETURN(const cv::Mat frame, image::ResizeSquare(rgb, kClassicInputSide));
  cv::Mat small;
  cv::resize(frame, small, cv::Size(kWorkSide, kWorkSide), 0, 0, cv::INTER_AREA);
  BalanceWhite(small);
  NormalizeGain(small);

  cv::Mat small_float, lab;
  small.convertTo(small_float, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(small_float, lab, cv::COLOR_RGB2Lab);  // L* in [0, 100]
  cv::Mat lightness;
  cv::extractChannel(lab, lightness, 0);

  FeatureVector result;
  result.encoder_id = id_;
  result.encoder_version = version_;
  result.values.assign(kClassicDim, 0.0f);
  float* v = result.values.data();
  ColourBlock(small, v + kColourOffset);
  LuminanceAndTextureBlocks(lightness, v + kLuminanceOffset, v + kTextureOffset);
  GradientBlock(lightness, v + kGradientOffset);

  const std::array<std::pair<int, float>, 4> blocks = {{
      {kColourOffset, kColourWeight},
      {kLuminanceOffset, kLuminanceWeight},
      {kGradientOffset, kGradientWeight},
      {kTextureOffset, kTextureWeight},
  }};
  const std::array<int, 4> ends = {kLuminanceOffset, kGradientOffset, kTextureOffset,
                                   kClassicDim};
  for (size_t b = 0; b < blocks.size(); ++b) {
    for (int i = blocks[b].first; i < ends[b]; ++i) v[i] *= blocks[b].second;
  }
  L2NormalizeInPlace(result.values);
  return result;
}

}  // namespace concepttree::encoder
