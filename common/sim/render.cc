#include "common/sim/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "common/sim/draw.h"
#include "common/sim/painter.h"
#include "common/util/status_macros.h"
#include <opencv2/imgproc.hpp>

namespace concepttree::sim {
namespace {

using draw::Poly;
using draw::Shading;
using draw::Xform;
using paint::PaintDoorFace;
using paint::Painter;
using paint::RectImg;
using paint::Shift;
using V3 = cv::Vec3f;

constexpr int kMargin = 16;      // background margin for the camera shift
constexpr int kNoiseMargin = 48;  // noise tables are larger so each frame takes another window

uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

Renderer::Renderer(const SceneLayout& layout, const Variation& variation) : layout_(layout), variation_(variation) {
  PaintBackground();
  // Lighting as one lookup table per channel.
  lut_.create(1, 256, CV_8UC3);
  const Lighting& l = variation_.lighting;
  const float gain[3] = {l.gain * (1.f + 0.5f * l.temperature), l.gain * (1.f + 0.06f * l.temperature),
                         l.gain * (1.f - 0.5f * l.temperature)};
  for (int i = 0; i < 256; ++i)
    for (int c = 0; c < 3; ++c) lut_.at<cv::Vec3b>(0, i)[c] = cv::saturate_cast<uint8_t>(i * gain[c] + l.bias);
  // The static background is lit once here; the dynamic layer is drawn in lit colours
  // (draw::ScopedTone), so no frame needs a per-pixel lighting pass.
  cv::LUT(background_, lut_, background_);
  for (int c = 0; c < 3; ++c) tone_gain_[c] = gain[c];
  tone_bias_ = l.bias;
  if (variation_.noise_sigma > 0.05f) {
    cv::RNG rng(Mix(variation_.seed ^ 0xA5A5A5A5ull));
    cv::Mat n(kFrameHeight + kNoiseMargin, kFrameWidth + kNoiseMargin, CV_16SC3);
    rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(variation_.noise_sigma));
    cv::Mat pos, neg;
    cv::max(n, cv::Scalar::all(0), pos);
    cv::max(-n, cv::Scalar::all(0), neg);
    pos.convertTo(noise_pos_, CV_8UC3);
    neg.convertTo(noise_neg_, CV_8UC3);
  }
}

// Long by design: painter's order of the static kitchen (wall, counter, appliances, shelves), one
// sequence.
void Renderer::PaintBackground() {
  const SceneLayout& L = layout_;
  const float light = variation_.lighting.direction;
  const int W = kFrameWidth + 2 * kMargin, H = kFrameHeight + 2 * kMargin;
  background_.create(H, W, CV_8UC3);
  cv::Mat& img = background_;
  const cv::Point2f o(kMargin, kMargin);
  std::mt19937_64 rng(Mix(variation_.seed ^ 0x5EEDull));
  std::uniform_real_distribution<float> u01(0.f, 1.f);

  // Wall: vertical falloff and a horizontal gradient towards the light.
  const float back_y = L.counter_back_y + kMargin;
  for (int y = 0; y < H; ++y) {
    cv::Vec3b* px = img.ptr<cv::Vec3b>(y);
    for (int x = 0; x < W; ++x) {
      const float fx = (x - W / 2.f) / (W / 2.f);
      float k = 0.93f + 0.07f * light * fx - 0.05f * fx * fx;
      if (y < back_y) {
        k *= 0.97f + 0.05f * (y / back_y);
        px[x] = cv::Vec3b(cv::saturate_cast<uint8_t>(232 * k), cv::saturate_cast<uint8_t>(226 * k),
                          cv::saturate_cast<uint8_t>(212 * k));
      } else {
        px[x] = cv::Vec3b(0, 0, 0);
      }
    }
  }
  // Tiled backsplash.
  const float tile_top = 330.f;
  for (float y = tile_top; y < L.counter_back_y; y += 34.f)
    draw::LineImage(img, cv::Point2f(0, y) + o, cv::Point2f(kFrameWidth, y) + o, V3(205, 200, 188), 1.2f);
  int row = 0;
  for (float y = tile_top; y < L.counter_back_y; y += 34.f, ++row)
    for (float x = (row % 2) * 26.f; x < kFrameWidth; x += 52.f)
      draw::LineImage(img, cv::Point2f(x, y) + o, cv::Point2f(x, std::min(y + 34.f, L.counter_back_y)) + o, V3(205, 200, 188), 1.2f);
  // Peripheral fittings (outside the centre crop): a window on the left, wall cupboards.
  draw::FillImageShaded(img, RectImg({30, 60, 200, 200}, o), Shading::Linear(V3(196, 220, 238), 0, 160 + kMargin, 100, 0.25f));
  draw::PolylineImage(img, RectImg({30, 60, 200, 200}, o), V3(240, 240, 236), 8.f, true);
  draw::LineImage(img, cv::Point2f(130, 60) + o, cv::Point2f(130, 260) + o, V3(240, 240, 236), 5.f);
  draw::FillImageShaded(img, RectImg({1030, 20, 240, 150}, o), Shading::Linear(V3(176, 128, 86), 0, 95 + kMargin, 75, 0.2f));
  draw::PolylineImage(img, RectImg({1040, 30, 105, 130}, o), V3(140, 100, 66), 2.f, true);
  draw::PolylineImage(img, RectImg({1155, 30, 105, 130}, o), V3(140, 100, 66), 2.f, true);

  // Counter top: a trapezoid that widens towards the camera, with grain.
  {
    const float y0 = L.counter_back_y, y1 = L.counter_front_y;
    const Poly top = Shift({{-40, y0}, {kFrameWidth + 40.f, y0}, {kFrameWidth + 60.f, y1}, {-60, y1}}, o);
    draw::FillImageShaded(img, top, Shading::Linear(V3(206, 188, 158), 0, (y0 + y1) / 2 + kMargin, (y1 - y0) / 2, -0.16f));
    for (int i = 0; i < 70; ++i) {
      const float y = y0 + 4 + u01(rng) * (y1 - y0 - 8), x = u01(rng) * kFrameWidth, len = 60 + 220 * u01(rng);
      draw::FillImage(img, Shift({{x, y}, {x + len, y + 0.6f}, {x + len, y + 1.6f}, {x, y + 1.f}}, o), V3(170, 150, 120), 0.18f);
    }
    draw::FillImage(img, Shift({{-60, y1}, {kFrameWidth + 60.f, y1}, {kFrameWidth + 60.f, y1 + 12}, {-60, y1 + 12}}, o), V3(224, 210, 184));
    draw::LineImage(img, cv::Point2f(0, y1) + o, cv::Point2f(kFrameWidth, y1) + o, V3(240, 230, 210), 1.5f);
    // Cupboard fronts below the counter.
    const float f0 = y1 + 12;
    draw::FillImageShaded(img, Shift({{-60, f0}, {kFrameWidth + 60.f, f0}, {kFrameWidth + 60.f, 760}, {-60, 760}}, o),
                          Shading::Linear(V3(150, 112, 78), 0, f0 + 60 + kMargin, 60, 0.2f));
    draw::SoftShadow(img, cv::Point2f(kFrameWidth / 2.f, f0 + 2) + o, cv::Size2f(kFrameWidth, 14), 0.35f);
    for (float x = 70; x < kFrameWidth; x += 214.f) {
      draw::LineImage(img, cv::Point2f(x, f0 + 6) + o, cv::Point2f(x, 760) + o, V3(96, 70, 48), 3.f);
      draw::LineImage(img, cv::Point2f(x + 60, f0 + 24) + o, cv::Point2f(x + 150, f0 + 24) + o, V3(186, 186, 190), 5.f);
    }
  }

  // Appliance bodies and interiors (the doors are drawn per frame).
  if (L.fridge) {
    const cv::Rect2f b = *L.fridge;
    draw::SoftShadow(img, cv::Point2f(b.x + b.width / 2 - light * 30, b.y + b.height) + o, cv::Size2f(b.width * 0.65f, 14), 0.45f);
    draw::FillImage(img, Shift({{b.x + b.width, b.y + 6}, {b.x + b.width + 14, b.y - 4}, {b.x + b.width + 14, b.y + b.height - 8},
                                {b.x + b.width, b.y + b.height}}, o), V3(198, 200, 204));
    draw::FillImage(img, Shift({{b.x, b.y}, {b.x + 10, b.y - 10}, {b.x + b.width + 14, b.y - 10}, {b.x + b.width, b.y}}, o),
                    V3(244, 245, 246));
    draw::FillImageShaded(img, RectImg(b, o), Shading::Linear(V3(232, 234, 236), 0, b.y + b.height / 2 + kMargin, b.height / 2, 0.08f));
    const cv::Rect2f in = L.fridge_interior;
    draw::FillImage(img, RectImg(in, o), V3(176, 188, 198));
    const cv::Rect2f back(in.x + 18, in.y + 14, in.width - 36, in.height - 24);
    draw::FillImageShaded(img, RectImg(back, o), Shading::Linear(V3(212, 222, 230), 0, back.y + back.height / 2 + kMargin, back.height / 2, 0.18f));
    draw::FillImage(img, Shift({{in.x, in.y}, {back.x, back.y}, {back.x, back.y + back.height}, {in.x, in.y + in.height}}, o), V3(190, 200, 210));
    draw::FillImage(img, Shift({{in.x + in.width, in.y}, {back.x + back.width, back.y}, {back.x + back.width, back.y + back.height},
                                {in.x + in.width, in.y + in.height}}, o), V3(168, 180, 192));
    for (float s : L.fridge_shelves) {
      draw::FillImage(img, Shift({{in.x + 2, s}, {in.x + in.width - 2, s}, {back.x + back.width, s - 10}, {back.x, s - 10}}, o),
                      V3(228, 238, 244), 0.7f);
      draw::LineImage(img, cv::Point2f(in.x + 2, s + 1) + o, cv::Point2f(in.x + in.width - 2, s + 1) + o, V3(150, 165, 178), 2.5f);
    }
    draw::Glow(img, cv::Point2f(in.x + in.width / 2, in.y + 8) + o, cv::Size2f(in.width * 0.6f, 70), V3(40, 40, 36), 0.6f);
    draw::FillImage(img, RectImg({b.x + 8, b.y + b.height - 8, b.width - 16, 10}, o), V3(60, 62, 66));
  }
  if (L.cabinet) {
    const cv::Rect2f b = *L.cabinet;
    draw::SoftShadow(img, cv::Point2f(b.x + b.width / 2 - light * 30, b.y + b.height) + o, cv::Size2f(b.width * 0.65f, 12), 0.45f);
    draw::FillImage(img, Shift({{b.x + b.width, b.y + 6}, {b.x + b.width + 12, b.y - 4}, {b.x + b.width + 12, b.y + b.height - 6},
                                {b.x + b.width, b.y + b.height}}, o), V3(130, 90, 58));
    draw::FillImage(img, Shift({{b.x, b.y}, {b.x + 8, b.y - 10}, {b.x + b.width + 12, b.y - 10}, {b.x + b.width, b.y}}, o), V3(196, 148, 100));
    draw::FillImageShaded(img, RectImg(b, o), Shading::Linear(V3(172, 122, 80), 0, b.y + b.height / 2 + kMargin, b.height / 2, 0.1f));
    const cv::Rect2f in = L.cabinet_interior;
    draw::FillImage(img, RectImg(in, o), V3(104, 74, 48));
    const cv::Rect2f back(in.x + 14, in.y + 10, in.width - 28, in.height - 16);
    draw::FillImageShaded(img, RectImg(back, o), Shading::Linear(V3(130, 94, 62), 0, back.y + back.height / 2 + kMargin, back.height / 2, 0.2f));
    for (float s : L.cabinet_shelves) {
      draw::FillImage(img, Shift({{in.x, s}, {in.x + in.width, s}, {back.x + back.width, s - 8}, {back.x, s - 8}}, o), V3(150, 108, 70));
      draw::FillImage(img, RectImg({in.x, s, in.width, 5}, o), V3(186, 138, 92));
    }
  }
  if (L.microwave) {
    const cv::Rect2f b = *L.microwave;
    draw::SoftShadow(img, cv::Point2f(b.x + b.width / 2 - light * 30, b.y + b.height) + o, cv::Size2f(b.width * 0.6f, 12), 0.45f);
    draw::FillImage(img, Shift({{b.x, b.y}, {b.x + 10, b.y - 12}, {b.x + b.width + 14, b.y - 12}, {b.x + b.width, b.y}}, o), V3(120, 122, 128));
    draw::FillImage(img, Shift({{b.x + b.width, b.y}, {b.x + b.width + 14, b.y - 12}, {b.x + b.width + 14, b.y + b.height - 10},
                                {b.x + b.width, b.y + b.height}}, o), V3(64, 66, 70));
    draw::FillImageShaded(img, RectImg(b, o), Shading::Linear(V3(92, 95, 100), 0, b.y + b.height / 2 + kMargin, b.height / 2, 0.15f));
    const cv::Rect2f in = L.microwave_interior;
    draw::FillImage(img, RectImg(in, o), V3(150, 150, 146));
    const cv::Rect2f back(in.x + 22, in.y + 16, in.width - 44, in.height - 30);
    draw::FillImageShaded(img, RectImg(back, o), Shading::Linear(V3(182, 182, 176), 0, back.y + back.height / 2 + kMargin, back.height / 2, 0.15f));
    draw::FillImage(img, Shift({{in.x, in.y + in.height}, {back.x, back.y + back.height}, {back.x + back.width, back.y + back.height},
                                {in.x + in.width, in.y + in.height}}, o), V3(132, 132, 128));
    draw::FillImage(img, draw::Ellipse(in.x + in.width / 2 + o.x, in.y + in.height - 9 + o.y, in.width * 0.4f, 9), V3(220, 226, 230), 0.45f);
    const cv::Rect2f pn = L.microwave_panel;
    draw::FillImageShaded(img, RectImg(pn, o), Shading::Linear(V3(52, 54, 58), 0, pn.y + pn.height / 2 + kMargin, pn.height / 2, 0.2f));
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c)
        draw::FillImage(img, Shift(draw::RoundRect(pn.x + 14 + c * 25.f, pn.y + 130 + r * 18.f, pn.x + 32 + c * 25.f, pn.y + 142 + r * 18.f, 3), o),
                        V3(120, 122, 128));
    const cv::Point2f k = L.microwave_knob + o;
    draw::FillImage(img, draw::Ellipse(k.x, k.y, 27, 27), V3(36, 37, 40));
    for (int i = 0; i < 8; ++i) {
      const float a = -3.14159f * 0.75f + i * 3.14159f * 1.5f / 7.f;
      draw::LineImage(img, k + cv::Point2f(30 * std::cos(a), 30 * std::sin(a)), k + cv::Point2f(34 * std::cos(a), 34 * std::sin(a)),
                      V3(190, 190, 196), 1.5f);
    }
  }
  // Light vignette.
  draw::SoftShadow(img, cv::Point2f(-80, H / 2.f), cv::Size2f(420, H), 0.18f);
  draw::SoftShadow(img, cv::Point2f(W + 80.f, H / 2.f), cv::Size2f(420, H), 0.18f);
}

// Long by design: painter's order: what is drawn later covers what is drawn earlier, so the layers
// stay in one sequence.
void Renderer::PaintDynamic(const ScenePose& pose, cv::Point2f cam, cv::Mat& img) const {
  const SceneLayout& L = layout_;
  const float light = variation_.lighting.direction;
  draw::Tone tone;
  for (int c = 0; c < 3; ++c) tone.gain[c] = tone_gain_[c];
  tone.bias = tone_bias_;
  const draw::ScopedTone lit(tone);
  Painter paint{img, light};

  // Draw list: (depth, item index, layer). Items inside an appliance come first (behind
  // the doors), then counter objects from back to front, carried objects last.
  struct Op {
    float depth;
    int item;
    int layer;
  };
  std::vector<Op> inside, outside;
  for (int i = 0; i < static_cast<int>(pose.items.size()); ++i) {
    const ItemPose& it = pose.items[i];
    const bool in = it.place == Place::kFridge || it.place == Place::kCabinet || it.place == Place::kMicrowave;
    (in ? inside : outside).push_back({it.depth, i, 1});
    if (it.kind == ItemKind::kBin) outside.push_back({it.depth - 1.f, i, 0});
  }
  auto by_depth = [](const Op& a, const Op& b) { return a.depth < b.depth; };
  std::stable_sort(inside.begin(), inside.end(), by_depth);
  std::stable_sort(outside.begin(), outside.end(), by_depth);

  for (const Op& op : inside) paint.Shadow(pose.items[op.item], cam);
  for (const Op& op : inside) paint.Item(pose.items[op.item], cam, op.layer);

  if (L.microwave && pose.microwave.lit) {
    // The lamp lights the cavity only.
    const cv::Rect2f in = L.microwave_interior;
    const cv::Rect cavity = cv::Rect(static_cast<int>(in.x + cam.x), static_cast<int>(in.y + cam.y), static_cast<int>(in.width),
                                     static_cast<int>(in.height)) &
                            cv::Rect(0, 0, img.cols, img.rows);
    if (!cavity.empty()) {
      cv::Mat roi = img(cavity);
      draw::Glow(roi, cv::Point2f(in.width / 2, in.height * 0.4f), cv::Size2f(in.width * 0.75f, in.height * 0.9f), V3(120, 90, 30), 0.7f);
    }
  }
  auto offset = [&](std::array<cv::Point2f, 4> q) {
    for (auto& p : q) p += cam;
    return q;
  };
  if (L.fridge_door) PaintDoorFace(img, offset(L.fridge_door->Quad(pose.fridge_door)), V3(238, 239, 241), V3(222, 228, 232), false, false);
  if (L.cabinet_door) PaintDoorFace(img, offset(L.cabinet_door->Quad(pose.cabinet_door)), V3(178, 128, 84), V3(150, 108, 70), false, true);
  if (L.microwave_door)
    PaintDoorFace(img, offset(L.microwave_door->Quad(pose.microwave_door)), V3(84, 86, 92), V3(120, 122, 126), true, false);
  if (L.microwave) {
    // Display and timer knob.
    const cv::Point2f d = L.microwave_display + cam;
    draw::FillImage(img, draw::RoundRect(d.x - 36, d.y - 13, d.x + 36, d.y + 13, 3), V3(14, 20, 18));
    char text[16];
    V3 col(70, 150, 100);
    switch (pose.microwave.display) {
      case MicrowaveDisplay::kClock: std::snprintf(text, sizeof(text), "12:00"); break;
      case MicrowaveDisplay::kHeating:
        std::snprintf(text, sizeof(text), "0:%02d", static_cast<int>(std::ceil(pose.microwave.seconds_left)));
        col = V3(110, 255, 150);
        break;
      case MicrowaveDisplay::kEnd:
        std::snprintf(text, sizeof(text), "End");
        col = V3(110, 255, 150);
        break;
    }
    int base = 0;
    const cv::Size ts = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 0.55, 1, &base);
    cv::putText(img, text, cv::Point(static_cast<int>(d.x - ts.width / 2.f), static_cast<int>(d.y + ts.height / 2.f)),
                cv::FONT_HERSHEY_SIMPLEX, 0.55,
                cv::Scalar(std::clamp(tone.Apply(col[0], 0), 0.f, 255.f), std::clamp(tone.Apply(col[1], 1), 0.f, 255.f),
                           std::clamp(tone.Apply(col[2], 2), 0.f, 255.f)),
                1, cv::LINE_AA);
    const cv::Point2f k = L.microwave_knob + cam;
    draw::FillImageShaded(img, draw::Ellipse(k.x, k.y, 21, 21), Shading::Sphere(V3(200, 202, 208), k.x, k.y, 21, 21, light, 0.3f));
    const float a = (pose.microwave.knob_deg - 135.f) * 3.14159f / 180.f;
    draw::LineImage(img, k + cv::Point2f(6 * std::cos(a), 6 * std::sin(a)), k + cv::Point2f(18 * std::cos(a), 18 * std::sin(a)),
                    V3(40, 40, 44), 3.f);
  }

  for (const Op& op : outside)
    if (op.layer == 1) paint.Shadow(pose.items[op.item], cam);
  for (const Op& op : outside) paint.Item(pose.items[op.item], cam, op.layer);

  if (pose.stream.on) {
    const cv::Point2f a = pose.stream.from + cam, b = pose.stream.to + cam;
    const Poly path = draw::Bezier(a, cv::Point2f(a.x + (b.x - a.x) * 0.2f, a.y + (b.y - a.y) * 0.7f), b, 10);
    if (pose.stream.powder) {
      std::mt19937_64 rng(Mix(static_cast<uint64_t>(pose.stream.from.x * 7 + pose.stream.from.y)));
      std::uniform_real_distribution<float> j(-2.5f, 2.5f);
      for (size_t i = 0; i < path.size(); ++i)
        for (int k = 0; k < 3; ++k)
          draw::FillImage(img, draw::Ellipse(path[i].x + j(rng), path[i].y + j(rng), 1.6f, 1.6f, 0, 6), V3(104, 66, 36));
    } else {
      const bool dark = IsDark(pose.stream.liquid);
      draw::PolylineImage(img, path, dark ? V3(58, 32, 18) : V3(176, 206, 228), 4.f);
      draw::PolylineImage(img, path, dark ? V3(100, 62, 40) : V3(232, 244, 252), 1.f);
    }
  }

  // The arm: base column, upper arm, forearm, hand and fingers (white links, dark joints).
  const std::vector<Capsule> caps = ArmCapsules(L, pose.arm);
  const V3 white(238, 238, 236), dark(44, 45, 50);
  auto link = [&](const Capsule& c, V3 colour, float gloss) {
    const cv::Point2f d = c.b - c.a;
    const float len = std::sqrt(d.dot(d));
    if (len < 1e-3f) return;
    const float tilt = std::atan2(-d.x / len, -d.y / len) * 180.f / 3.14159265f;
    const Xform xf = Xform::Make(c.a, 1.f, tilt, c.a, cam);
    draw::FillShaded(img, xf, draw::RoundRect(-c.radius, -c.radius * 0.6f, c.radius, len + c.radius * 0.6f, c.radius * 0.9f),
                     Shading::Cylinder(colour, 0, len / 2, c.radius, len / 2, light, gloss));
  };
  draw::FillImage(img, draw::Ellipse(L.arm_base.x + cam.x, L.arm_base.y + cam.y - 4, 50, 12), V3(70, 72, 76));
  link(caps[0], white, 0.3f);
  link(caps[1], white, 0.35f);
  const cv::Point2f sh = caps[1].a + cam, el = caps[1].b + cam, wr = caps[2].b + cam;
  draw::FillImageShaded(img, draw::Ellipse(sh.x, sh.y, 34, 34), Shading::Sphere(dark, sh.x, sh.y, 34, 34, light, 0.25f));
  draw::FillImage(img, draw::Ellipse(sh.x, sh.y, 14, 14), V3(236, 236, 234));
  link(caps[2], white, 0.35f);
  draw::FillImageShaded(img, draw::Ellipse(el.x, el.y, 30, 30), Shading::Sphere(white, el.x, el.y, 30, 30, light, 0.3f));
  draw::FillImage(img, draw::Ellipse(el.x, el.y, 18, 18), dark);
  // Hand and fingers.
  const cv::Point2f hd = caps[4].b - caps[3].a;
  const float hl = std::sqrt(hd.dot(hd));
  const cv::Point2f dir = hl > 1e-3f ? hd * (1.f / hl) : cv::Point2f(0, 1);
  const cv::Point2f nrm(-dir.y, dir.x);
  link(caps[3], white, 0.3f);
  draw::FillImageShaded(img, draw::Ellipse(wr.x, wr.y, 24, 24), Shading::Sphere(dark, wr.x, wr.y, 24, 24, light, 0.25f));
  const cv::Point2f palm = caps[3].b + cam;
  draw::FillImage(img, {palm + nrm * 26.f, palm - nrm * 26.f, palm - nrm * 26.f + dir * 10.f, palm + nrm * 26.f + dir * 10.f}, V3(210, 210, 208));
  const float spread = 5.f + 14.f * std::clamp(pose.arm.grip, 0.f, 1.f);
  for (float sgn : {-1.f, 1.f}) {
    const cv::Point2f f0 = palm + dir * 8.f + nrm * (sgn * spread), f1 = caps[4].b + cam + nrm * (sgn * spread);
    draw::LineImage(img, f0, f1, V3(70, 72, 78), 8.f);
    draw::LineImage(img, f0 + nrm * (sgn * -1.5f), f1 + nrm * (sgn * -1.5f), V3(120, 122, 128), 2.f);
  }
}

void Renderer::PostProcess(uint64_t frame_key, cv::Rect region, cv::Mat& img) const {
  // Optics (blur), then the sensor's noise; the lighting is already in the colours.
  if (variation_.blur_sigma >= 0.3f) {
    const int k = variation_.blur_sigma < 0.8f ? 3 : 5;  // enough support for sigma <= 1.3
    cv::GaussianBlur(img, img, cv::Size(k, k), variation_.blur_sigma);
  }
  if (!noise_pos_.empty()) {
    const uint64_t h = Mix(frame_key * 0x9E37u + 17);
    const int ox = static_cast<int>(h % kNoiseMargin), oy = static_cast<int>((h >> 20) % kNoiseMargin);
    const cv::Rect r(ox + region.x, oy + region.y, region.width, region.height);
    cv::add(img, noise_pos_(r), img);
    cv::subtract(img, noise_neg_(r), img);
  }
}

void Renderer::RenderRegion(const ScenePose& pose, uint64_t frame_key, cv::Rect region, cv::Mat* out) const {
  // Camera: the episode's shift plus a pixel of shake per frame (integer, so the painted
  // background and the dynamic layer move together).
  const uint64_t h = Mix(frame_key ^ (variation_.seed << 1));
  const float sx = ((h & 0xFFFF) / 65535.f * 2.f - 1.f) * variation_.camera_shake;
  const float sy = (((h >> 16) & 0xFFFF) / 65535.f * 2.f - 1.f) * variation_.camera_shake;
  const int dx = std::clamp(static_cast<int>(std::lround(variation_.camera_shift.x + sx)), -kMargin, kMargin);
  const int dy = std::clamp(static_cast<int>(std::lround(variation_.camera_shift.y + sy)), -kMargin, kMargin);
  const cv::Rect bg(kMargin - dx + region.x, kMargin - dy + region.y, region.width, region.height);
  const cv::Point2f cam(static_cast<float>(dx), static_cast<float>(dy));
  if (region == cv::Rect(0, 0, kFrameWidth, kFrameHeight)) {
    background_(bg).copyTo(*out);
    PaintDynamic(pose, cam, *out);
  } else {
    // Everything is drawn in full-frame coordinates, so the region is pixel for pixel what
    // the full frame holds there; only the region gets the background.
    // One canvas per thread, reused: a fresh 2.7 MB buffer per frame costs page faults.
    static thread_local cv::Mat canvas;
    canvas.create(kFrameHeight, kFrameWidth, CV_8UC3);
    background_(bg).copyTo(canvas(region));
    PaintDynamic(pose, cam, canvas);
    // A continuous copy: OpenCV's filters treat ROI views differently at their borders.
    canvas(region).copyTo(*out);
  }
  PostProcess(frame_key, region, *out);
}

void Renderer::RenderInto(const ScenePose& pose, uint64_t frame_key, cv::Mat* out) const {
  RenderRegion(pose, frame_key, cv::Rect(0, 0, kFrameWidth, kFrameHeight), out);
}

cv::Mat Renderer::Render(const ScenePose& pose, uint64_t frame_key) const {
  cv::Mat out;
  RenderInto(pose, frame_key, &out);
  return out;
}

cv::Mat Renderer::RenderCentreSquare(const ScenePose& pose, uint64_t frame_key) const {
  // A few columns either side so the blur sees the same neighbours as in the full frame.
  constexpr int kPad = 4;
  static thread_local cv::Mat wide;
  RenderRegion(pose, frame_key, cv::Rect(kCropX0 - kPad, 0, kFrameHeight + 2 * kPad, kFrameHeight), &wide);
  return wide(cv::Rect(kPad, 0, kFrameHeight, kFrameHeight)).clone();
}

cv::Mat Renderer::RenderModelInput(const ScenePose& pose, uint64_t frame_key, int side) const {
  constexpr int kPad = 4;
  static thread_local cv::Mat wide;
  RenderRegion(pose, frame_key, cv::Rect(kCropX0 - kPad, 0, kFrameHeight + 2 * kPad, kFrameHeight), &wide);
  const cv::Mat square = wide(cv::Rect(kPad, 0, kFrameHeight, kFrameHeight));
  if (side == kFrameHeight) return square.clone();
  // As image::ResizeSquare: INTER_AREA when shrinking, INTER_LINEAR when enlarging.
  cv::Mat out;
  cv::resize(square, out, cv::Size(side, side), 0, 0, side < kFrameHeight ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

absl::StatusOr<cv::Mat> RenderState(const State& state, const Variation& variation, std::string_view skill, float progress) {
  const SceneModel model(state.task(), variation);
  const Renderer renderer(model.layout(), model.variation());
  if (skill.empty()) return renderer.Render(model.RestPose(state), 0);
  ASSIGN_OR_RETURN(State after, state.Apply(skill));
  const int frame = std::clamp(static_cast<int>(std::lround(progress * (kSkillFrames - 1))), 0, kSkillFrames - 1);
  return renderer.Render(model.WindowPose(state, skill, after, frame), static_cast<uint64_t>(frame));
}

}  // namespace concepttree::sim
