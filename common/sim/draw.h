// Drawing helpers for the renderer (internal to ct_sim): anti-aliased sub-pixel polygons,
// shaded fills (cylinder / sphere / linear light falloff with a highlight), alpha blends
// and soft shadows, all restricted to the shape's bounding box so a frame stays cheap.
//
//   draw::Xform xf = draw::Xform::For(item, camera_offset);   // local (x right, y up) -> image
//   draw::FillShaded(img, xf, {{-10, 0}, {10, 0}, {10, 40}, {-10, 40}},
//                    draw::Shading::Cylinder({200, 30, 30}, 0, 20, 10, 20, light));
//
// Images are CV_8UC3 RGB. Thread-safety: free functions; callers own the image. The tone
// (ScopedTone) is per thread.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace concepttree::sim::draw {

// Similarity transform from an item's local frame (x right, y up, unscaled pixels, origin
// at the base centre) into image pixels, with an optional rotation about `pivot`.
struct Xform {
  cv::Point2f base;
  float scale = 1.f;
  float cos_a = 1.f, sin_a = 0.f;
  cv::Point2f pivot;
  cv::Point2f offset;  // camera shift added last

  static Xform Make(cv::Point2f base, float scale, float tilt_deg, cv::Point2f pivot, cv::Point2f offset);
  cv::Point2f operator()(cv::Point2f local) const;
  cv::Point2f operator()(float x, float y) const { return (*this)(cv::Point2f(x, y)); }
  cv::Point2f Inverse(cv::Point2f image) const;
  // The same frame translated by a local offset (for sub-parts).
  Xform Translated(cv::Point2f local) const;
};

struct Shading {
  enum class Kind { kFlat, kCylinder, kCylinderLying, kSphere, kLinear };
  Kind kind = Kind::kFlat;
  cv::Vec3f colour;          // RGB
  cv::Point2f centre;        // local
  float half_w = 1.f, half_h = 1.f;
  float light = 0.f;         // -1..1, > 0 light from the right
  float gloss = 0.35f;       // highlight strength
  float contrast = 1.f;      // scales the shading falloff

  static Shading Flat(cv::Vec3f c);
  static Shading Cylinder(cv::Vec3f c, float cx, float cy, float half_w, float half_h, float light, float gloss = 0.35f);
  // A cylinder lying along local x: the falloff runs across local y.
  static Shading CylinderLying(cv::Vec3f c, float cx, float cy, float half_w, float half_h, float light, float gloss = 0.35f);
  static Shading Sphere(cv::Vec3f c, float cx, float cy, float half_w, float half_h, float light, float gloss = 0.4f);
  // Vertical falloff: `top` brighter by `contrast` relative to the bottom.
  static Shading Linear(cv::Vec3f c, float cx, float cy, float half_h, float contrast);
};

using Poly = std::vector<cv::Point2f>;

// The camera's tone response (lighting gain per channel and bias): every colour a drawing
// function writes passes through it while a ScopedTone is alive on this thread, so objects
// are drawn already lit on a background that was lit once (instead of re-lighting every
// pixel of every frame).
struct Tone {
  float gain[3] = {1.f, 1.f, 1.f};
  float bias = 0.f;
  float Apply(float v, int channel) const { return v * gain[channel] + bias; }
};
class ScopedTone {
 public:
  explicit ScopedTone(const Tone& tone);
  ~ScopedTone();
  ScopedTone(const ScopedTone&) = delete;
  ScopedTone& operator=(const ScopedTone&) = delete;

 private:
  const Tone* previous_;
};

// Polygons in local coordinates, transformed by `xf`.
void FillShaded(cv::Mat& img, const Xform& xf, const Poly& local, const Shading& shading, float alpha = 1.f);
void Fill(cv::Mat& img, const Xform& xf, const Poly& local, cv::Vec3f colour, float alpha = 1.f);
// Polygons already in image coordinates (FillImageShaded: the shading centre in image
// pixels too; its v axis points up the image).
void FillImage(cv::Mat& img, const Poly& pts, cv::Vec3f colour, float alpha = 1.f);
void FillImageShaded(cv::Mat& img, const Poly& pts, const Shading& shading_in_image, float alpha = 1.f);
void Line(cv::Mat& img, const Xform& xf, cv::Point2f a, cv::Point2f b, cv::Vec3f colour, float thickness);
void LineImage(cv::Mat& img, cv::Point2f a, cv::Point2f b, cv::Vec3f colour, float thickness);
void PolylineImage(cv::Mat& img, const Poly& pts, cv::Vec3f colour, float thickness, bool closed = false);

// Local-space shapes.
Poly Rect(float x0, float y0, float x1, float y1);
Poly Ellipse(float cx, float cy, float rx, float ry, float rot_deg = 0.f, int n = 28);
Poly RoundRect(float x0, float y0, float x1, float y1, float r, int n = 5);
// Quadratic Bezier sampled into n points.
Poly Bezier(cv::Point2f a, cv::Point2f ctrl, cv::Point2f b, int n = 12);

// Multiplies the pixels in an elliptical falloff by (1 - strength * falloff).
void SoftShadow(cv::Mat& img, cv::Point2f centre, cv::Size2f axes, float strength);
// Adds `strength` * colour in an elliptical falloff (a lamp's glow).
void Glow(cv::Mat& img, cv::Point2f centre, cv::Size2f axes, cv::Vec3f colour, float strength);

}  // namespace concepttree::sim::draw
