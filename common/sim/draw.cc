#include "common/sim/draw.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace concepttree::sim::draw {
namespace {

constexpr int kShift = 4;  // sub-pixel bits for OpenCV's fixed-point polygon filling
thread_local const Tone* g_tone = nullptr;

// A colour as the camera records it under the current tone.
inline float Toned(float v, int c) { return g_tone ? g_tone->Apply(v, c) : v; }
cv::Vec3f Toned(cv::Vec3f v) { return {Toned(v[0], 0), Toned(v[1], 1), Toned(v[2], 2)}; }
cv::Scalar TonedScalar(cv::Vec3f v) {
  const cv::Vec3f t = Toned(v);
  return cv::Scalar(std::clamp(t[0], 0.f, 255.f), std::clamp(t[1], 0.f, 255.f), std::clamp(t[2], 0.f, 255.f));
}
constexpr float kOne = 1 << kShift;

cv::Point Fixed(cv::Point2f p, cv::Point origin = {0, 0}) {
  return {static_cast<int>(std::lround((p.x - origin.x) * kOne)), static_cast<int>(std::lround((p.y - origin.y) * kOne))};
}

// Integer bounding box of `pts` (plus a pixel of margin) clipped to the image.
cv::Rect Bounds(const cv::Mat& img, const Poly& pts) {
  float x0 = 1e9f, y0 = 1e9f, x1 = -1e9f, y1 = -1e9f;
  for (const auto& p : pts) x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  cv::Rect r(static_cast<int>(std::floor(x0)) - 1, static_cast<int>(std::floor(y0)) - 1,
             static_cast<int>(std::ceil(x1 - x0)) + 3, static_cast<int>(std::ceil(y1 - y0)) + 3);
  return r & cv::Rect(0, 0, img.cols, img.rows);
}

// Coverage mask (0..255, anti-aliased) of `pts` inside `roi`.
cv::Mat Mask(const cv::Rect& roi, const Poly& pts) {
  cv::Mat mask(roi.size(), CV_8U, cv::Scalar(0));
  std::vector<cv::Point> fixed;
  fixed.reserve(pts.size());
  for (const auto& p : pts) fixed.push_back(Fixed(p, roi.tl()));
  const cv::Point* data = fixed.data();
  const int n = static_cast<int>(fixed.size());
  cv::fillPoly(mask, &data, &n, 1, cv::Scalar(255), cv::LINE_AA, kShift);
  return mask;
}

// exp(-x) for x >= 0, to a few per cent (highlights only need the shape).
inline float ExpNeg(float x) {
  float t = 1.f - x * (1.f / 16.f);
  if (t <= 0.f) return 0.f;
  t *= t, t *= t, t *= t, t *= t;
  return t;
}

float Factor(const Shading& s, float u, float v, float* spec) {
  *spec = 0.f;
  switch (s.kind) {
    case Shading::Kind::kFlat: return 1.f;
    case Shading::Kind::kCylinderLying:
      std::swap(u, v);
      u = -u;
      [[fallthrough]];
    case Shading::Kind::kCylinder: {
      const float uu = std::clamp(u, -1.f, 1.f);
      const float n = std::sqrt(std::max(0.f, 1.f - uu * uu));
      // Lambert on the cylinder with the light a little in front and to one side.
      const float lam = 0.55f + 0.45f * (0.75f * n + 0.35f * s.light * uu);
      const float hl = std::clamp(0.35f * s.light - 0.25f, -0.8f, 0.8f);
      const float d = (uu - hl) / 0.16f;
      *spec = s.gloss * ExpNeg(d * d);
      return 1.f + (lam - 0.85f) * s.contrast;
    }
    case Shading::Kind::kSphere: {
      const float r2 = u * u + v * v;
      const float n = std::sqrt(std::max(0.f, 1.f - std::min(1.f, r2)));
      const float lam = 0.5f + 0.5f * (0.7f * n + 0.3f * (s.light * u + 0.6f * v));
      const float hx = u - (0.3f * s.light - 0.15f), hy = v - 0.4f;
      *spec = s.gloss * ExpNeg((hx * hx + hy * hy) * (1.f / 0.035f));
      return 1.f + (lam - 0.8f) * s.contrast;
    }
    case Shading::Kind::kLinear: return 1.f + 0.5f * s.contrast * std::clamp(v, -1.f, 1.f);
  }
  return 1.f;
}

template <typename LocalOf>
void ShadeRoi(cv::Mat& img, const Poly& pts, const Shading& s, float alpha, LocalOf local_of) {
  const cv::Rect roi = Bounds(img, pts);
  if (roi.empty()) return;
  const cv::Mat mask = Mask(roi, pts);
  // The normalised shading coordinates are affine in the pixel position.
  const cv::Point2f o = local_of(cv::Point2f(roi.x + 0.5f, roi.y + 0.5f));
  const cv::Point2f ex = local_of(cv::Point2f(roi.x + 1.5f, roi.y + 0.5f)) - o;
  const cv::Point2f ey = local_of(cv::Point2f(roi.x + 0.5f, roi.y + 1.5f)) - o;
  const float u0 = (o.x - s.centre.x) / s.half_w, v0 = (o.y - s.centre.y) / s.half_h;
  const float dux = ex.x / s.half_w, duy = ey.x / s.half_w, dvx = ex.y / s.half_h, dvy = ey.y / s.half_h;
  const int a255 = static_cast<int>(std::lround(alpha * 255.f));

  // One-dimensional shadings (everything but the sphere) use a colour table over the
  // coordinate they depend on.
  const bool one_d = s.kind != Shading::Kind::kSphere;
  constexpr int kLut = 512;
  constexpr float kRange = 1.6f;  // table covers [-kRange, kRange]
  cv::Vec3b lut[kLut];
  float tx = 0, ty = 0, t0 = 0;  // the table coordinate as an affine function
  if (one_d) {
    // The cylinder varies across u; the lying cylinder (Factor swaps u and v) and the
    // linear falloff vary along v.
    const bool along_u = s.kind == Shading::Kind::kCylinder;
    for (int i = 0; i < kLut; ++i) {
      const float t = -kRange + (2.f * kRange) * (i + 0.5f) / kLut;
      float spec = 0.f;
      const float f = along_u ? Factor(s, t, 0.f, &spec) : Factor(s, 0.f, t, &spec);
      for (int c = 0; c < 3; ++c)
        lut[i][c] = cv::saturate_cast<uint8_t>(Toned(s.colour[c] * f + spec * (255.f - s.colour[c] * f), c));
    }
    if (along_u) tx = dux, ty = duy, t0 = u0;
    else tx = dvx, ty = dvy, t0 = v0;
  }
  const float to_index = kLut / (2.f * kRange);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    cv::Vec3b* px = img.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (m[x] == 0) continue;
      cv::Vec3b col;
      if (one_d) {
        const float t = t0 + tx * x + ty * y;
        const int i = std::clamp(static_cast<int>((t + kRange) * to_index), 0, kLut - 1);
        col = lut[i];
      } else {
        const float u = u0 + dux * x + duy * y, v = v0 + dvx * x + dvy * y;
        float spec = 0.f;
        const float f = Factor(s, u, v, &spec);
        for (int c = 0; c < 3; ++c)
          col[c] = cv::saturate_cast<uint8_t>(Toned(s.colour[c] * f + spec * (255.f - s.colour[c] * f), c));
      }
      const int a = (a255 * m[x] + 127) / 255;
      if (a >= 255) {
        px[x] = col;
      } else {
        for (int c = 0; c < 3; ++c) px[x][c] = static_cast<uint8_t>((px[x][c] * (255 - a) + col[c] * a + 127) / 255);
      }
    }
  }
}

}  // namespace

ScopedTone::ScopedTone(const Tone& tone) : previous_(g_tone) { g_tone = &tone; }
ScopedTone::~ScopedTone() { g_tone = previous_; }

Xform Xform::Make(cv::Point2f base, float scale, float tilt_deg, cv::Point2f pivot, cv::Point2f offset) {
  Xform x;
  x.base = base;
  x.scale = scale;
  const float a = tilt_deg * 3.14159265f / 180.f;
  x.cos_a = std::cos(a);
  x.sin_a = std::sin(a);
  x.pivot = pivot;
  x.offset = offset;
  return x;
}

cv::Point2f Xform::operator()(cv::Point2f l) const {
  const cv::Point2f p(base.x + scale * l.x, base.y - scale * l.y);
  const cv::Point2f d = p - pivot;
  return pivot + cv::Point2f(cos_a * d.x + sin_a * d.y, -sin_a * d.x + cos_a * d.y) + offset;
}

cv::Point2f Xform::Inverse(cv::Point2f img) const {
  const cv::Point2f d = img - offset - pivot;
  const cv::Point2f p = pivot + cv::Point2f(cos_a * d.x - sin_a * d.y, sin_a * d.x + cos_a * d.y);
  return {(p.x - base.x) / scale, (base.y - p.y) / scale};
}

Xform Xform::Translated(cv::Point2f l) const {
  Xform x = *this;
  x.base = cv::Point2f(base.x + scale * l.x, base.y - scale * l.y);
  return x;
}

Shading Shading::Flat(cv::Vec3f c) {
  Shading s;
  s.colour = c;
  return s;
}
Shading Shading::Cylinder(cv::Vec3f c, float cx, float cy, float hw, float hh, float light, float gloss) {
  Shading s;
  s.kind = Kind::kCylinder;
  s.colour = c;
  s.centre = {cx, cy};
  s.half_w = hw;
  s.half_h = hh;
  s.light = light;
  s.gloss = gloss;
  return s;
}
Shading Shading::CylinderLying(cv::Vec3f c, float cx, float cy, float hw, float hh, float light, float gloss) {
  Shading s = Cylinder(c, cx, cy, hw, hh, light, gloss);
  s.kind = Kind::kCylinderLying;
  return s;
}
Shading Shading::Sphere(cv::Vec3f c, float cx, float cy, float hw, float hh, float light, float gloss) {
  Shading s = Cylinder(c, cx, cy, hw, hh, light, gloss);
  s.kind = Kind::kSphere;
  return s;
}
Shading Shading::Linear(cv::Vec3f c, float cx, float cy, float hh, float contrast) {
  Shading s;
  s.kind = Kind::kLinear;
  s.colour = c;
  s.centre = {cx, cy};
  s.half_h = hh;
  s.contrast = contrast;
  return s;
}

void FillShaded(cv::Mat& img, const Xform& xf, const Poly& local, const Shading& s, float alpha) {
  Poly pts;
  pts.reserve(local.size());
  for (const auto& p : local) pts.push_back(xf(p));
  if (s.kind == Shading::Kind::kFlat) {
    FillImage(img, pts, s.colour, alpha);
    return;
  }
  ShadeRoi(img, pts, s, alpha, [&](cv::Point2f p) { return xf.Inverse(p); });
}

void Fill(cv::Mat& img, const Xform& xf, const Poly& local, cv::Vec3f colour, float alpha) {
  Poly pts;
  pts.reserve(local.size());
  for (const auto& p : local) pts.push_back(xf(p));
  FillImage(img, pts, colour, alpha);
}

void FillImage(cv::Mat& img, const Poly& pts, cv::Vec3f colour, float alpha) {
  if (pts.size() < 3) return;
  if (alpha >= 0.999f) {
    std::vector<cv::Point> fixed;
    fixed.reserve(pts.size());
    for (const auto& p : pts) fixed.push_back(Fixed(p));
    const cv::Point* data = fixed.data();
    const int n = static_cast<int>(fixed.size());
    cv::fillPoly(img, &data, &n, 1, TonedScalar(colour), cv::LINE_AA, kShift);
    return;
  }
  ShadeRoi(img, pts, Shading::Flat(colour), alpha, [](cv::Point2f p) { return p; });
}

void FillImageShaded(cv::Mat& img, const Poly& pts, const Shading& s, float alpha) {
  if (pts.size() < 3) return;
  // Image-space shading: `s.centre` is in image pixels; the shading's v axis points up.
  Shading flipped = s;
  flipped.centre.y = -s.centre.y;
  ShadeRoi(img, pts, flipped, alpha, [](cv::Point2f p) { return cv::Point2f(p.x, -p.y); });
}

void Line(cv::Mat& img, const Xform& xf, cv::Point2f a, cv::Point2f b, cv::Vec3f colour, float thickness) {
  LineImage(img, xf(a), xf(b), colour, thickness * xf.scale);
}

void LineImage(cv::Mat& img, cv::Point2f a, cv::Point2f b, cv::Vec3f colour, float thickness) {
  cv::line(img, Fixed(a), Fixed(b), TonedScalar(colour),
           std::max(1, static_cast<int>(std::lround(thickness))), cv::LINE_AA, kShift);
}

void PolylineImage(cv::Mat& img, const Poly& pts, cv::Vec3f colour, float thickness, bool closed) {
  if (pts.size() < 2) return;
  std::vector<cv::Point> fixed;
  for (const auto& p : pts) fixed.push_back(Fixed(p));
  cv::polylines(img, fixed, closed, TonedScalar(colour),
                std::max(1, static_cast<int>(std::lround(thickness))), cv::LINE_AA, kShift);
}

Poly Rect(float x0, float y0, float x1, float y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

Poly Ellipse(float cx, float cy, float rx, float ry, float rot_deg, int n) {
  Poly p;
  p.reserve(n);
  const float r = rot_deg * 3.14159265f / 180.f, cr = std::cos(r), sr = std::sin(r);
  for (int i = 0; i < n; ++i) {
    const float t = 2.f * 3.14159265f * i / n;
    const float x = rx * std::cos(t), y = ry * std::sin(t);
    p.push_back({cx + cr * x - sr * y, cy + sr * x + cr * y});
  }
  return p;
}

Poly RoundRect(float x0, float y0, float x1, float y1, float r, int n) {
  r = std::min({r, (x1 - x0) / 2, (y1 - y0) / 2});
  Poly p;
  const float pi = 3.14159265f;
  const cv::Point2f cs[4] = {{x1 - r, y0 + r}, {x1 - r, y1 - r}, {x0 + r, y1 - r}, {x0 + r, y0 + r}};
  for (int c = 0; c < 4; ++c) {
    for (int i = 0; i <= n; ++i) {
      const float t = -pi / 2 + c * pi / 2 + (pi / 2) * i / n;
      p.push_back({cs[c].x + r * std::cos(t), cs[c].y + r * std::sin(t)});
    }
  }
  return p;
}

Poly Bezier(cv::Point2f a, cv::Point2f ctrl, cv::Point2f b, int n) {
  Poly p;
  for (int i = 0; i < n; ++i) {
    const float t = static_cast<float>(i) / (n - 1);
    p.push_back(a * ((1 - t) * (1 - t)) + ctrl * (2 * t * (1 - t)) + b * (t * t));
  }
  return p;
}

namespace {

// Calls shade(pixel, d) for every pixel of `img` whose centre lies inside the ellipse at `c`
// with semi-axes `axes`, d = the squared normalised distance from the centre (0 at the
// centre, < 1 inside). The one loop of the soft effects below.
template <typename Shade>
void ForEachPixelInEllipse(cv::Mat& img, cv::Point2f c, cv::Size2f axes, Shade shade) {
  if (axes.width <= 0 || axes.height <= 0) return;
  const cv::Rect roi = cv::Rect(static_cast<int>(std::floor(c.x - axes.width)), static_cast<int>(std::floor(c.y - axes.height)),
                                static_cast<int>(2 * axes.width) + 3, static_cast<int>(2 * axes.height) + 3) &
                       cv::Rect(0, 0, img.cols, img.rows);
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    cv::Vec3b* px = img.ptr<cv::Vec3b>(y);
    const float dy = (y + 0.5f - c.y) / axes.height;
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const float dx = (x + 0.5f - c.x) / axes.width;
      const float d = dx * dx + dy * dy;
      if (d >= 1.f) continue;
      shade(px[x], d);
    }
  }
}

}  // namespace

void SoftShadow(cv::Mat& img, cv::Point2f c, cv::Size2f axes, float strength) {
  ForEachPixelInEllipse(img, c, axes, [strength](cv::Vec3b& px, float d) {
    const float fall = (1.f - d) * (1.f - d);
    const float k = 1.f - strength * fall;
    for (int ch = 0; ch < 3; ++ch) px[ch] = static_cast<uint8_t>(px[ch] * k);
  });
}

void Glow(cv::Mat& img, cv::Point2f c, cv::Size2f axes, cv::Vec3f colour, float strength) {
  ForEachPixelInEllipse(img, c, axes, [&colour, strength](cv::Vec3b& px, float d) {
    const float k = strength * (1.f - d);
    // Added light is scaled by the gain (no bias: it adds to a pixel already toned).
    for (int ch = 0; ch < 3; ++ch)
      px[ch] = cv::saturate_cast<uint8_t>(px[ch] + colour[ch] * k * (g_tone ? g_tone->gain[ch] : 1.f));
  });
}

}  // namespace concepttree::sim::draw
