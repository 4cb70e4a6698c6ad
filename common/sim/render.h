// The side-camera renderer: a ScenePose drawn as a 1280x720 RGB frame with OpenCV
// primitives (shaded fills, soft shadows, glass and liquids by alpha, the arm in front),
// then the episode's lighting, blur and sensor noise.
//
//   SceneModel model(TaskId::kCoffee, SampleVariation(TaskId::kCoffee, Split::kTrain, 3));
//   Renderer renderer(model.layout(), model.variation());   // paints the static background once
//   cv::Mat frame = renderer.Render(model.RestPose(state), /*frame_key=*/0);  // CV_8UC3 RGB
//
// A frame is a pure function of (layout, variation, pose, frame_key): frame_key seeds the
// per-frame sensor noise and camera shake (use the frame's index in its episode).
// Constructing a Renderer costs a few tens of milliseconds (background, noise tables);
// Render costs a few milliseconds.
//
// Thread-safety: Render is const and touches no shared mutable state; one Renderer may
// serve several threads.
#pragma once

#include <cstdint>
#include <string_view>

#include "absl/status/statusor.h"
#include "common/sim/scene.h"
#include "common/sim/variation.h"
#include <opencv2/core.hpp>

namespace concepttree::sim {

class Renderer {
 public:
  Renderer(const SceneLayout& layout, const Variation& variation);

  // 1280x720 CV_8UC3, RGB.
  cv::Mat Render(const ScenePose& pose, uint64_t frame_key) const;
  // Same, into `out` (reallocated only if its size or type differ).
  void RenderInto(const ScenePose& pose, uint64_t frame_key, cv::Mat* out) const;

  // Only the centre 720x720 square (x in [280, 1000)), pixel for pixel what Render gives
  // there: what the pipeline keeps (paper App. H), at about half the cost.
  cv::Mat RenderCentreSquare(const ScenePose& pose, uint64_t frame_key) const;
  // The model's input: the centre square resized to side x side, exactly
  // image::Preprocess(Render(pose, frame_key)) for side > 0, without the intermediate copies.
  cv::Mat RenderModelInput(const ScenePose& pose, uint64_t frame_key, int side = 256) const;

  const SceneLayout& layout() const { return layout_; }
  const Variation& variation() const { return variation_; }

 private:
  void PaintBackground();
  void PaintDynamic(const ScenePose& pose, cv::Point2f cam, cv::Mat& img) const;
  void PostProcess(uint64_t frame_key, cv::Rect region, cv::Mat& img) const;
  void RenderRegion(const ScenePose& pose, uint64_t frame_key, cv::Rect region, cv::Mat* out) const;

  SceneLayout layout_;
  Variation variation_;
  cv::Mat background_;           // frame plus a margin on every side (camera shift)
  cv::Mat noise_pos_, noise_neg_;  // |noise| split by sign, larger than a frame
  cv::Mat lut_;                  // lighting: 1x256 CV_8UC3 (applied to the background once)
  float tone_gain_[3] = {1.f, 1.f, 1.f};  // the same lighting for the dynamic layer's colours
  float tone_bias_ = 0.f;
};

// Convenience for one frame: builds the model and renderer (slow for many frames; keep a
// Renderer for those). progress in [0, 1] picks the frame inside the window of `skill`;
// an empty skill renders the decision frame of `state`. Errors: the skill's own
// (not in the library, preconditions).
absl::StatusOr<cv::Mat> RenderState(const State& state, const Variation& variation, std::string_view skill = {},
                    float progress = 0.f);

}  // namespace concepttree::sim
