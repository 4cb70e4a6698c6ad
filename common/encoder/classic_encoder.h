// Training-free 512-d encoder from OpenCV features: the product's embedded
// default, so the whole stack runs without pretrained weights.
//
// The image (any size, CV_8UC3 RGB) is resized to 256x256 and then to a
// 128x128 working copy, white-balanced (grey world: each channel's mean scaled
// to the mean grey, gain in [0.5, 2]) and gain-normalised (98th percentile of
// max(R,G,B) -> 235, gain in [0.5, 2]) so that a lighting change does not
// swamp small cues. The feature is the concatenation of four spatially
// resolved blocks (spatial layout matters: "mango inside the fridge" is a
// colour at a place, "door open" an appearance change of a region):
//
//   block        grid   per cell                                        dims
//   colour       4x4    12 hue bins (soft, circular) + 4 achromatic       256
//                       value bins (black/dark/light/white), saturation-
//                       weighted split; Hellinger (sqrt of fractions)
//   luminance    8x8    mean CIE L*, centred: (L - 50) / 50                 64
//   gradients    4x4    8 unsigned orientation bins, magnitude-weighted,   128
//                       soft in angle; normalised over the whole image,
//                       Hellinger
//   texture      8x8    standard deviation of L* / 50                       64
//                                                                  total  512
//
// Each block has a fixed scale (colour and gradient blocks have unit norm by
// construction, the others are bounded by 1) and a fixed weight; the result
// is L2-normalised. Deterministic: no randomness, no learned parameters.
// Change kClassicEncoderVersion whenever any of this changes (a test pins a
// fingerprint of the features to the version string).
//
// Usage:
//   ClassicEncoder enc;
//   ASSIGN_OR_RETURN(FeatureVector h, enc.Encode(frame_rgb));  // 512 floats
//
// Thread-safety: stateless; Encode may be called concurrently.
#pragma once

#include <string>

#include "common/encoder/encoder.h"

namespace concepttree::encoder {

inline constexpr int kClassicDim = 512;
inline constexpr int kClassicInputSide = 256;
inline constexpr std::string_view kClassicEncoderVersion =
    "2.greyworld.gain98.hsv4x4x16.lum8x8.grad4x4x8.tex8x8";

class ClassicEncoder final : public Encoder {
 public:
  ClassicEncoder();

  const std::string& id() const override { return id_; }
  const std::string& version() const override { return version_; }
  int dim() const override { return kClassicDim; }

  absl::StatusOr<FeatureVector> Encode(const cv::Mat& rgb) const override;

 private:
  std::string id_;
  std::string version_;
};

}  // namespace concepttree::encoder
