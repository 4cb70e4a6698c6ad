// The painter of the simulated kitchen's objects: each fruit, box, cup, pot, appliance and
// door as shaded 2-D shapes in the object's local frame (draw.h), for render.cc. Internal to
// common/sim; header-only so the renderer's hot loops inline it (render.cc is built -O2).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/sim/draw.h"
#include "common/sim/state.h"

namespace concepttree::sim::paint {

using draw::Poly;
using draw::Shading;
using draw::Xform;
using V3 = cv::Vec3f;

inline V3 Scale(V3 c, float k) { return {c[0] * k, c[1] * k, c[2] * k}; }
inline V3 FromVec3b(cv::Vec3b c) { return {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])}; }
inline cv::Point2f QuadAt(const std::array<cv::Point2f, 4>& q, float u, float v) {
  const cv::Point2f top = q[0] + (q[1] - q[0]) * u, bot = q[3] + (q[2] - q[3]) * u;
  return top + (bot - top) * v;
}
inline Poly SubQuad(const std::array<cv::Point2f, 4>& q, float u0, float u1, float v0, float v1) {
  return {QuadAt(q, u0, v0), QuadAt(q, u1, v0), QuadAt(q, u1, v1), QuadAt(q, u0, v1)};
}
inline Poly Shift(Poly p, cv::Point2f d) {
  for (auto& x : p) x += d;
  return p;
}
inline Poly RectImg(const cv::Rect2f& r, cv::Point2f d) {
  return {cv::Point2f(r.x, r.y) + d, cv::Point2f(r.x + r.width, r.y) + d, cv::Point2f(r.x + r.width, r.y + r.height) + d,
          cv::Point2f(r.x, r.y + r.height) + d};
}

// Clips a local polygon to y <= h (the part of a vessel below its liquid level).
inline Poly ClipBelow(const Poly& in, float h) {
  Poly out;
  for (size_t i = 0; i < in.size(); ++i) {
    const cv::Point2f a = in[i], b = in[(i + 1) % in.size()];
    const bool ia = a.y <= h, ib = b.y <= h;
    if (ia) out.push_back(a);
    if (ia != ib) {
      const float t = (h - a.y) / (b.y - a.y);
      out.push_back(a + (b - a) * t);
    }
  }
  return out;
}

Xform ItemXform(const ItemPose& it, cv::Point2f cam) { return Xform::Make(it.base, it.scale, it.tilt_deg, it.pivot, cam); }

// ------------------------------------------------------------------ item painters
struct Painter {
  cv::Mat& img;
  float light;  // -1..1

  void Glass(const Xform& xf, const Poly& body, float alpha = 0.26f, V3 tint = V3(214, 226, 236)) {
    draw::Fill(img, xf, body, tint, alpha);
    Poly pts;
    for (const auto& p : body) pts.push_back(xf(p));
    draw::PolylineImage(img, pts, V3(150, 160, 170), 1.2f, true);
  }
  void Highlight(const Xform& xf, float x, float y0, float y1, float w = 3.f, float alpha = 0.35f) {
    draw::Fill(img, xf, draw::Rect(x, y0, x + w, y1), V3(255, 255, 255), alpha);
  }
  void LiquidIn(const Xform& xf, const Poly& body, float level, float height, Liquid liquid, float rim_rx) {
    if (liquid == Liquid::kNone || level <= 0.f) return;
    const float h = std::max(1.5f, level * height);
    const Poly fill = ClipBelow(body, h);
    if (fill.size() < 3) return;
    const bool dark = IsDark(liquid);
    const V3 c = liquid == Liquid::kCoffee ? V3(58, 33, 18) : liquid == Liquid::kCola ? V3(62, 26, 14) : V3(168, 200, 226);
    draw::FillShaded(img, xf, fill, Shading::Cylinder(c, 0, h / 2, rim_rx, h / 2 + 1, light, dark ? 0.15f : 0.1f),
                     dark ? 0.9f : 0.42f);
    // Surface line.
    float x0 = 1e9f, x1 = -1e9f;
    for (const auto& p : fill)
      if (std::abs(p.y - h) < 0.01f) x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
    if (x1 > x0) draw::Line(img, xf, {x0 + 1, h}, {x1 - 1, h}, dark ? V3(95, 60, 35) : V3(225, 240, 250), 1.2f);
  }

  void Mango(const Xform& xf) {
    draw::FillShaded(img, xf, draw::Ellipse(0, 21, 27, 20, 10), Shading::Sphere(V3(92, 158, 48), 0, 21, 27, 20, light, 0.3f));
    draw::Fill(img, xf, draw::Ellipse(-9, 28, 10, 7, 20), V3(150, 178, 60), 0.35f);
    draw::Line(img, xf, {6, 40}, {9, 45}, V3(90, 60, 30), 2.5f);
  }
  void Lemon(const Xform& xf) {
    const Shading s = Shading::Sphere(V3(240, 210, 46), 0, 19, 24, 18, light, 0.35f);
    draw::FillShaded(img, xf, draw::Ellipse(0, 19, 22, 17.5f), s);
    draw::FillShaded(img, xf, draw::Ellipse(-22, 19, 4.5f, 3.5f), s);
    draw::FillShaded(img, xf, draw::Ellipse(22, 19, 4.5f, 3.5f), s);
  }
  void Orange(const Xform& xf) {
    draw::FillShaded(img, xf, draw::Ellipse(0, 23, 23, 23), Shading::Sphere(V3(242, 132, 22), 0, 23, 23, 23, light, 0.3f));
    for (int i = 0; i < 7; ++i) {
      const float a = i * 0.9f, r = 6.f + (i % 3) * 5.f;
      draw::Fill(img, xf, draw::Ellipse(r * std::cos(a), 23 + r * std::sin(a), 1.3f, 1.3f, 0, 8), V3(190, 95, 15), 0.35f);
    }
    draw::Fill(img, xf, draw::Ellipse(0, 45, 3, 2, 0, 10), V3(70, 110, 40));
  }
  void Box(const Xform& xf, float w, float h, float d, V3 front, V3 side, V3 top) {
    const float x0 = -w / 2, x1 = w / 2 - d;
    draw::FillShaded(img, xf, draw::Rect(x0, 0, x1, h - d), Shading::Linear(front, 0, (h - d) / 2, (h - d) / 2, 0.15f));
    draw::Fill(img, xf, {{x1, 0}, {x1 + d, d}, {x1 + d, h}, {x1, h - d}}, side);
    draw::Fill(img, xf, {{x0, h - d}, {x1, h - d}, {x1 + d, h}, {x0 + d, h}}, top);
  }
  void CheezIt(const Xform& xf) {
    Box(xf, 50, 64, 6, V3(204, 34, 28), V3(150, 24, 20), V3(226, 74, 56));
    draw::Fill(img, xf, draw::Ellipse(-3, 35, 14, 8), V3(250, 206, 46));
    draw::Fill(img, xf, draw::Rect(-18, 14, 10, 19), V3(245, 238, 225));
    draw::Fill(img, xf, draw::Rect(-18, 46, 8, 50), V3(250, 206, 46));
  }
  void JellO(const Xform& xf) {
    Box(xf, 48, 36, 6, V3(238, 231, 212), V3(198, 190, 172), V3(250, 246, 235));
    draw::Fill(img, xf, draw::Rect(-24, 20, 18, 24), V3(70, 100, 180));
    draw::Fill(img, xf, draw::Ellipse(-6, 11, 9, 4.5f), V3(206, 46, 56));
  }
  void LyingRod(const Xform& xf, float x0, float x1, float y0, float y1, V3 c, float gloss = 0.35f) {
    const float r = (y1 - y0) / 2;
    draw::FillShaded(img, xf, draw::RoundRect(x0, y0, x1, y1, r * 0.9f),
                     Shading::CylinderLying(c, (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, r, light, gloss));
  }
  void Elongated(const Xform& xf, bool red, int style) {
    if (red) {
      switch (style) {
        case 0: {  // chili pepper: a tapered curve with a green stem
          Poly top, bottom;
          for (int i = 0; i <= 16; ++i) {
            const float t = i / 16.f, x = -54 + 104 * t, yc = 9 + 7 * std::sin(3.14159f * t) - 3 * t;
            const float w = 1.5f + 8.f * std::pow(t, 0.6f);
            top.push_back({x, yc + w}), bottom.push_back({x, yc - w});
          }
          Poly shape = top;
          for (auto it = bottom.rbegin(); it != bottom.rend(); ++it) shape.push_back(*it);
          draw::FillShaded(img, xf, shape, Shading::CylinderLying(V3(200, 26, 20), 0, 12, 54, 9, light, 0.45f));
          draw::Fill(img, xf, draw::RoundRect(48, 8, 58, 16, 2), V3(62, 120, 40));
          break;
        }
        case 1:  // red marker
          LyingRod(xf, -50, 38, 2, 20, V3(206, 30, 36));
          LyingRod(xf, 36, 56, 3, 19, V3(150, 20, 26));
          draw::Fill(img, xf, draw::Rect(-30, 9, 10, 13), V3(245, 240, 235));
          break;
        case 2:  // red spatula (test)
          LyingRod(xf, -56, 14, 6, 14, V3(190, 32, 30));
          draw::FillShaded(img, xf, draw::RoundRect(12, 1, 56, 20, 6), Shading::Linear(V3(212, 52, 40), 34, 10, 10, 0.3f));
          break;
        default:  // red pencil (test)
          LyingRod(xf, -52, 40, 5, 17, V3(214, 42, 40), 0.2f);
          draw::Fill(img, xf, {{40, 5}, {40, 17}, {56, 11}}, V3(230, 200, 150));
          draw::Fill(img, xf, {{51, 9}, {51, 13}, {56, 11}}, V3(50, 50, 50));
          break;
      }
    } else {
      switch (style) {
        case 0: {  // banana
          Poly shape;
          for (int i = 0; i <= 16; ++i) {
            const float t = i / 16.f, x = -56 + 112 * t;
            shape.push_back({x, 6 + 14 * std::pow(2 * t - 1, 2.f)});
          }
          for (int i = 16; i >= 0; --i) {
            const float t = i / 16.f, x = -52 + 104 * t;
            shape.push_back({x, 18 + 6 * std::pow(2 * t - 1, 2.f) + 3 * (1 - std::abs(2 * t - 1))});
          }
          draw::FillShaded(img, xf, shape, Shading::CylinderLying(V3(242, 212, 52), 0, 14, 56, 8, light, 0.3f));
          draw::Fill(img, xf, draw::Ellipse(-55, 20, 3, 3), V3(100, 70, 30));
          draw::Fill(img, xf, draw::Ellipse(55, 20, 3, 3), V3(100, 70, 30));
          break;
        }
        case 1:  // yellow marker
          LyingRod(xf, -50, 38, 2, 20, V3(238, 204, 34));
          LyingRod(xf, 36, 56, 3, 19, V3(40, 40, 44));
          break;
        case 2: {  // corn cob (test)
          LyingRod(xf, -44, 40, 2, 22, V3(236, 192, 48), 0.2f);
          for (int i = 0; i < 9; ++i)
            for (int j = 0; j < 3; ++j)
              draw::Fill(img, xf, draw::Ellipse(-38 + i * 9.f, 6 + j * 6.f, 2.6f, 2.2f, 0, 8), V3(210, 160, 30), 0.6f);
          draw::Fill(img, xf, {{38, 2}, {56, 6}, {58, 14}, {38, 22}}, V3(110, 150, 60));
          break;
        }
        default:  // yellow toothbrush (test)
          LyingRod(xf, -56, 36, 7, 14, V3(240, 216, 40), 0.4f);
          draw::Fill(img, xf, draw::RoundRect(34, 6, 48, 13, 2), V3(240, 216, 40));
          draw::Fill(img, xf, draw::Rect(36, 13, 48, 22), V3(240, 245, 250));
          break;
      }
    }
  }
  void Bread(const Xform& xf) {
    Poly loaf = {{-44, 0}, {44, 0}, {45, 20}};
    for (int i = 0; i <= 12; ++i) {
      const float t = i / 12.f * 3.14159f;
      loaf.push_back({44 * std::cos(t), 20 + 26 * std::sin(t)});
    }
    loaf.push_back({-45, 20});
    draw::FillShaded(img, xf, loaf, Shading::Linear(V3(196, 132, 66), 0, 23, 23, -0.45f));
    draw::Fill(img, xf, draw::Rect(-44, 0, 44, 5), V3(150, 96, 48), 0.6f);
    for (int i = -1; i <= 1; ++i)
      draw::Line(img, xf, {i * 22.f - 8, 34 + (i == 0 ? 8.f : 0.f)}, {i * 22.f + 8, 40 + (i == 0 ? 6.f : 0.f)}, V3(228, 186, 120), 2.f);
  }
  void Plate(const Xform& xf) {
    draw::Fill(img, xf, draw::Ellipse(0, 9, 70, 10), V3(196, 196, 192));
    draw::FillShaded(img, xf, draw::Ellipse(0, 12, 75, 11), Shading::Sphere(V3(238, 238, 234), 0, 12, 75, 11, light, 0.15f));
    draw::Fill(img, xf, draw::Ellipse(0, 12.5f, 55, 7), V3(222, 222, 216));
  }
  void IceCup(const Xform& xf, const Contents& c) {
    const Poly body = {{-17, 0}, {17, 0}, {22, 58}, {-22, 58}};
    LiquidIn(xf, body, c.level, 54, c.liquid, 20);
    // Ice cubes.
    const float top = c.empty() ? 26.f : std::max(18.f, c.level * 54);
    for (int i = 0; i < 4; ++i) {
      const float x = -11 + (i % 2) * 11.f + (i / 2) * 4.f, y = top - 14 + (i / 2) * 9.f;
      draw::Fill(img, xf, draw::Ellipse(x, y, 6, 5.5f, 20.f * i, 6), V3(226, 240, 248), 0.7f);
    }
    // A light blue plastic cup: tinted so it reads against the white fridge.
    Glass(xf, body, 0.42f, V3(150, 190, 225));
    draw::Fill(img, xf, draw::Ellipse(0, 58, 22, 3.5f), V3(200, 225, 245), 0.6f);
    Highlight(xf, -15, 6, 52);
  }
  void ColaCan(const Xform& xf) {
    draw::FillShaded(img, xf, draw::Rect(-15, 3, 15, 52), Shading::Cylinder(V3(206, 24, 34), 0, 28, 15, 25, light, 0.45f));
    const Shading metal = Shading::Cylinder(V3(196, 198, 204), 0, 28, 15, 25, light, 0.5f);
    draw::FillShaded(img, xf, draw::Rect(-13.5f, 52, 13.5f, 56), metal);
    draw::FillShaded(img, xf, draw::Rect(-13.5f, 0, 13.5f, 3), metal);
    Poly wave = draw::Bezier({-15, 22}, {0, 34}, {15, 26}, 10);
    Poly back = draw::Bezier({15, 30}, {0, 38}, {-15, 27}, 10);
    wave.insert(wave.end(), back.begin(), back.end());
    draw::Fill(img, xf, wave, V3(246, 246, 246));
  }
  void Milk(const Xform& xf) {
    const Shading white = Shading::Cylinder(V3(246, 246, 242), 0, 40, 21, 40, light, 0.25f);
    draw::FillShaded(img, xf, draw::RoundRect(-21, 0, 21, 66, 6), white);
    draw::FillShaded(img, xf, {{-20, 64}, {20, 64}, {9, 82}, {-9, 82}}, white);
    draw::FillShaded(img, xf, draw::Rect(-8, 81, 8, 90), white);
    draw::FillShaded(img, xf, draw::RoundRect(-10, 89, 10, 98, 2), Shading::Cylinder(V3(40, 90, 200), 0, 94, 10, 5, light));
    draw::FillShaded(img, xf, draw::Rect(-21, 22, 21, 46), Shading::Cylinder(V3(72, 132, 212), 0, 34, 21, 12, light, 0.2f));
    draw::Fill(img, xf, draw::Ellipse(0, 34, 11, 6), V3(246, 246, 242));
  }
  void Straw(const Xform& xf) {
    draw::Fill(img, xf, draw::Rect(-3, 0, 3, 86), V3(246, 246, 246));
    for (float y = 4; y < 84; y += 12) draw::Fill(img, xf, {{-3, y}, {3, y + 4}, {3, y + 8}, {-3, y + 4}}, V3(214, 44, 54));
  }
  void BinBack(const Xform& xf) {
    draw::Fill(img, xf, {{-46, 2}, {46, 2}, {56, 78}, {-56, 78}}, V3(58, 62, 66));
    draw::Fill(img, xf, draw::Ellipse(0, 78, 56, 8), V3(40, 43, 46));
  }
  void BinFront(const Xform& xf) {
    const V3 wire(82, 88, 92);
    for (float x = -44; x <= 44; x += 11) draw::Line(img, xf, {x, 2}, {x * 56.f / 46.f, 76}, wire, 2.6f);
    draw::FillShaded(img, xf, {{-47, 0}, {47, 0}, {48, 9}, {-48, 9}}, Shading::Cylinder(V3(96, 102, 108), 0, 5, 48, 5, light));
    draw::Line(img, xf, {-51, 40}, {51, 40}, wire, 2.f);
    Poly rim;
    for (int i = 0; i <= 16; ++i) {
      const float t = 3.14159f * i / 16.f;
      rim.push_back(xf(cv::Point2f(-56 * std::cos(t), 78 - 8 * std::sin(t))));
    }
    draw::PolylineImage(img, rim, V3(120, 126, 132), 4.f * xf.scale);
  }
  void Funnel(const Xform& xf, float load) {
    const Shading ceramic = Shading::Cylinder(V3(238, 238, 234), 0, 28, 38, 24, light, 0.3f);
    draw::FillShaded(img, xf, draw::Rect(-16, 0, 16, 8), ceramic);
    draw::FillShaded(img, xf, {{-14, 8}, {14, 8}, {38, 46}, {-38, 46}}, ceramic);
    for (float x : {-18.f, -6.f, 6.f, 18.f}) draw::Line(img, xf, {x * 0.45f, 10}, {x, 44}, V3(214, 214, 210), 1.f);
    draw::Fill(img, xf, draw::Ellipse(0, 47, 39, 7), V3(248, 248, 246));
    draw::Fill(img, xf, draw::Ellipse(0, 47.5f, 33, 5), V3(176, 176, 174));
    const int l = static_cast<int>(std::lround(load));
    if (l > 0) {
      const V3 c = l == 1 ? V3(122, 82, 48) : l == 2 ? V3(84, 52, 30) : V3(68, 44, 27);
      draw::Fill(img, xf, draw::Ellipse(0, 47.5f, 30, 4.2f), c);
      if (l == 2)
        for (int i = 0; i < 5; ++i) draw::Fill(img, xf, draw::Ellipse(-18 + i * 9.f, 47.5f + (i % 2), 1.6f, 1.1f, 0, 8), V3(160, 120, 80));
    }
    draw::Line(img, xf, {38, 38}, {46, 34}, V3(226, 226, 222), 3.f);
  }
  Poly PotBody() const {
    return {{-30, 0}, {30, 0}, {40, 22}, {41, 42}, {33, 72}, {30, 84}, {36, 92}, {-42, 93}, {-31, 84}, {-34, 72}, {-41, 42}, {-40, 22}};
  }
  void Pot(const Xform& xf, const Contents& c) {
    const Poly body = PotBody();
    LiquidIn(xf, body, c.level, 88, c.liquid, 40);
    Glass(xf, body, 0.22f);
    Highlight(xf, -33, 20, 60, 4.f, 0.3f);
    draw::PolylineImage(img, {xf({36, 70}), xf({56, 66}), xf({58, 30}), xf({40, 24})}, V3(34, 34, 38), 7.f * xf.scale);
    draw::FillShaded(img, xf, draw::Rect(-31, 76, 31, 82), Shading::Cylinder(V3(60, 60, 64), 0, 79, 31, 3, light));
  }
  void Kettle(const Xform& xf, const Contents& c) {
    draw::PolylineImage(img, {xf({44, 88}), xf({70, 84}), xf({76, 46}), xf({50, 22})}, V3(34, 34, 36), 10.f * xf.scale);
    draw::FillShaded(img, xf, {{-46, 80}, {-64, 98}, {-57, 102}, {-40, 92}}, Shading::Flat(V3(170, 174, 178)));
    draw::FillShaded(img, xf, {{-54, 10}, {54, 10}, {46, 96}, {-46, 96}}, Shading::Cylinder(V3(192, 196, 201), 0, 53, 52, 43, light, 0.55f));
    draw::Fill(img, xf, draw::Rect(22, 20, 30, 88), V3(60, 64, 70), 0.8f);
    if (!c.empty()) draw::Fill(img, xf, draw::Rect(23, 21, 29, 21 + 66 * std::min(1.f, c.level)), V3(150, 196, 230), 0.9f);
    draw::FillShaded(img, xf, draw::Rect(-57, 0, 57, 11), Shading::Cylinder(V3(46, 46, 50), 0, 5, 57, 5, light, 0.2f));
    draw::Fill(img, xf, draw::Ellipse(0, 97, 45, 6), V3(168, 171, 176));
    draw::FillShaded(img, xf, draw::RoundRect(-9, 99, 9, 110, 3), Shading::Cylinder(V3(40, 40, 44), 0, 104, 9, 5, light));
  }
  void Gooseneck(const Xform& xf) {
    const V3 black(50, 50, 54);
    draw::PolylineImage(img, {xf({34, 52}), xf({56, 48}), xf({58, 16}), xf({34, 10})}, V3(38, 38, 40), 8.f * xf.scale);
    Poly spout = draw::Bezier({-22, 12}, {-50, 10}, {-44, 44}, 10);
    Poly spout2 = draw::Bezier({-44, 44}, {-40, 72}, {-56, 80}, 10);
    spout.insert(spout.end(), spout2.begin() + 1, spout2.end());
    Poly img_spout;
    for (const auto& p : spout) img_spout.push_back(xf(p));
    draw::PolylineImage(img, img_spout, black, 6.f * xf.scale);
    Poly hl;
    for (const auto& p : spout) hl.push_back(xf(p + cv::Point2f(1.2f, 1.2f)));
    draw::PolylineImage(img, hl, V3(110, 110, 116), 1.f);
    draw::FillShaded(img, xf, draw::RoundRect(-28, 0, 36, 58, 10), Shading::Cylinder(black, 4, 29, 32, 29, light, 0.22f));
    draw::Fill(img, xf, draw::Ellipse(4, 59, 26, 4.5f), V3(66, 66, 70));
    draw::FillShaded(img, xf, draw::RoundRect(-2, 60, 10, 68, 3), Shading::Cylinder(V3(170, 140, 100), 4, 64, 6, 4, light));
  }
  void Cup(const Xform& xf, const Contents& c) {
    const Poly body = {{-20, 0}, {20, 0}, {23, 58}, {-23, 58}};
    LiquidIn(xf, body, c.level, 56, c.liquid, 22);
    Glass(xf, body, 0.24f);
    draw::Fill(img, xf, draw::Rect(-20, 0, 20, 4), V3(210, 222, 232), 0.5f);
    draw::Fill(img, xf, draw::Ellipse(0, 58, 23, 3.5f), V3(230, 238, 245), 0.45f);
    Highlight(xf, -17, 8, 52);
  }
  void CoffeeCup(const Xform& xf, const Contents& c) {
    const V3 cream(236, 228, 214);
    draw::PolylineImage(img, {xf({22, 40}), xf({36, 38}), xf({36, 14}), xf({22, 12})}, Scale(cream, 0.85f), 6.f * xf.scale);
    draw::FillShaded(img, xf, draw::Rect(-24, 0, 24, 48), Shading::Cylinder(cream, 0, 24, 24, 24, light, 0.3f));
    draw::Fill(img, xf, draw::Ellipse(0, 48, 24, 5), Scale(cream, 1.04f));
    V3 inside(150, 140, 128);
    if (!c.empty()) inside = IsDark(c.liquid) ? V3(52, 30, 16) : V3(170, 188, 202);
    draw::Fill(img, xf, draw::Ellipse(0, 48, 21, 3.6f), inside);
  }
  void PowderDish(const Xform& xf, float load) {
    Poly bowl;
    for (int i = 0; i <= 14; ++i) {
      const float t = 3.14159f * i / 14.f;
      bowl.push_back({-34 * std::cos(t), 22 - 22 * std::sin(t)});
    }
    draw::FillShaded(img, xf, bowl, Shading::Cylinder(V3(74, 96, 128), 0, 11, 34, 11, light, 0.3f));
    draw::Fill(img, xf, draw::Ellipse(0, 22, 34, 5), V3(100, 124, 156));
    if (load > 0.05f) {
      draw::FillShaded(img, xf, draw::Ellipse(0, 23, 29, 4 + 6 * load), Shading::Sphere(V3(112, 72, 40), 0, 23, 29, 10, light, 0.05f));
      for (int i = 0; i < 6; ++i) draw::Fill(img, xf, draw::Ellipse(-15 + i * 6.f, 24 + (i % 3) * 2.f, 1.2f, 1.f, 0, 6), V3(80, 50, 28));
    }
  }
  void Distractor(const Xform& xf, int style, V3 c) {
    switch (static_cast<DistractorCategory>(style)) {
      case DistractorCategory::kBlueBlock:
        Box(xf, 44, 44, 7, c, Scale(c, 0.7f), Scale(c, 1.15f));
        break;
      case DistractorCategory::kSaltShaker:
        draw::FillShaded(img, xf, draw::RoundRect(-12, 0, 12, 46, 4), Shading::Cylinder(c, 0, 23, 12, 23, light, 0.4f));
        draw::FillShaded(img, xf, draw::RoundRect(-12, 45, 12, 62, 5), Shading::Cylinder(V3(170, 172, 178), 0, 53, 12, 8, light, 0.6f));
        break;
      case DistractorCategory::kPottedPlant:
        for (int i = 0; i < 7; ++i) {
          const float a = -70.f + i * 23.f;
          const float r = a * 3.14159f / 180.f, len = 24.f + (i % 3) * 6.f;
          draw::FillShaded(img, xf, draw::Ellipse(len * std::sin(r) * 0.8f, 36 + len * std::cos(r) * 0.8f, len * 0.55f, 5.5f, 90.f - a),
                           Shading::Linear(V3(48, 118, 52), 0, 50, 20, 0.3f));
        }
        draw::FillShaded(img, xf, {{-18, 0}, {18, 0}, {24, 36}, {-24, 36}}, Shading::Cylinder(c, 0, 18, 24, 18, light, 0.15f));
        draw::Fill(img, xf, draw::Rect(-25, 31, 25, 38), Scale(c, 1.1f));
        break;
      case DistractorCategory::kTapeRoll:
        draw::FillShaded(img, xf, draw::Ellipse(0, 14, 27, 14), Shading::Sphere(c, 0, 14, 27, 14, light, 0.2f));
        draw::Fill(img, xf, draw::Ellipse(0, 17, 13, 6), V3(120, 104, 86));
        break;
      case DistractorCategory::kPurpleVase:
        draw::FillShaded(img, xf, {{-13, 0}, {13, 0}, {20, 28}, {10, 60}, {14, 84}, {-14, 84}, {-10, 60}, {-20, 28}},
                         Shading::Cylinder(c, 0, 40, 20, 40, light, 0.5f));
        break;
      case DistractorCategory::kTealTin:
        draw::FillShaded(img, xf, draw::Rect(-26, 0, 26, 37), Shading::Cylinder(c, 0, 18, 26, 18, light, 0.45f));
        draw::FillShaded(img, xf, draw::Rect(-27, 36, 27, 42), Shading::Cylinder(Scale(c, 0.75f), 0, 39, 27, 3, light));
        break;
      case DistractorCategory::kRubberDuck:
        draw::FillShaded(img, xf, draw::Ellipse(-2, 16, 25, 16), Shading::Sphere(c, -2, 16, 25, 16, light, 0.3f));
        draw::FillShaded(img, xf, draw::Ellipse(12, 35, 12, 11), Shading::Sphere(c, 12, 35, 12, 11, light, 0.3f));
        draw::Fill(img, xf, {{22, 36}, {32, 33}, {23, 30}}, V3(240, 140, 30));
        draw::Fill(img, xf, draw::Ellipse(15, 38, 1.8f, 1.8f, 0, 8), V3(20, 20, 20));
        break;
      case DistractorCategory::kBookStack: {
        const V3 covers[3] = {c, V3(40, 60, 110), V3(140, 40, 40)};
        const float y[4] = {0, 13, 26, 38};
        const float x0[3] = {-42, -38, -40}, x1[3] = {42, 40, 36};
        for (int i = 0; i < 3; ++i) {
          draw::FillShaded(img, xf, draw::Rect(x0[i], y[i], x1[i], y[i + 1]), Shading::Linear(covers[i], 0, y[i] + 6, 6, 0.2f));
          draw::Fill(img, xf, draw::Rect(x1[i] - 5, y[i] + 2, x1[i] - 1, y[i + 1] - 2), V3(236, 232, 220));
        }
        break;
      }
    }
  }

  // layer: 0 = back part (only the bin has one), 1 = the item.
  void Item(const ItemPose& it, cv::Point2f cam, int layer) {
    const Xform xf = ItemXform(it, cam);
    if (layer == 0) {
      if (it.kind == ItemKind::kBin) BinBack(xf);
      return;
    }
    switch (it.kind) {
      case ItemKind::kMango: Mango(xf); break;
      case ItemKind::kLemon: Lemon(xf); break;
      case ItemKind::kOrange: Orange(xf); break;
      case ItemKind::kCheezIt: CheezIt(xf); break;
      case ItemKind::kJellO: JellO(xf); break;
      case ItemKind::kElongatedRed: Elongated(xf, true, it.style); break;
      case ItemKind::kElongatedYellow: Elongated(xf, false, it.style); break;
      case ItemKind::kBread: Bread(xf); break;
      case ItemKind::kPlate: Plate(xf); break;
      case ItemKind::kIceCup: IceCup(xf, it.contents); break;
      case ItemKind::kColaCan: ColaCan(xf); break;
      case ItemKind::kMilk: Milk(xf); break;
      case ItemKind::kStraw: Straw(xf); break;
      case ItemKind::kBin: BinFront(xf); break;
      case ItemKind::kFunnel: Funnel(xf, it.load); break;
      case ItemKind::kPot: Pot(xf, it.contents); break;
      case ItemKind::kKettle: Kettle(xf, it.contents); break;
      case ItemKind::kGooseneck: Gooseneck(xf); break;
      case ItemKind::kCup: Cup(xf, it.contents); break;
      case ItemKind::kCoffeeCup: CoffeeCup(xf, it.contents); break;
      case ItemKind::kPowderDish: PowderDish(xf, it.load); break;
      case ItemKind::kDistractor: Distractor(xf, it.style, FromVec3b(it.colour)); break;
    }
  }

  void Shadow(const ItemPose& it, cv::Point2f cam) {
    if (it.place == Place::kGripper || it.place == Place::kInCup || it.place == Place::kOnPot || it.place == Place::kBin) return;
    const cv::Rect2f b = ItemBounds(it);
    const float inside = (it.place == Place::kFridge || it.place == Place::kCabinet || it.place == Place::kMicrowave) ? 0.7f : 1.f;
    draw::SoftShadow(img, it.base + cam + cv::Point2f(-light * 16.f, -1.f), cv::Size2f(b.width * 0.62f + 6.f, 7.f * it.scale),
                     0.42f * inside);
  }
};

// ------------------------------------------------------------------ appliances
inline void PaintDoorFace(cv::Mat& img, const std::array<cv::Point2f, 4>& q, V3 outer, V3 inner, bool glass_window, bool wood) {
  const bool outside = q[1].x > q[0].x;  // left hinge: the outer face shows until the door passes 90 degrees
  const float width = std::abs(q[1].x - q[0].x);
  if (width < 1.f) {
    draw::LineImage(img, q[0] + (q[3] - q[0]) * 0.f, q[3], Scale(outer, 0.7f), 3.f);
    return;
  }
  const Poly quad(q.begin(), q.end());
  if (outside) {
    const Shading face = Shading::Linear(outer, 0, (q[0].y + q[3].y) / 2, (q[3].y - q[0].y) / 2, 0.12f);
    if (glass_window) {
      // A frame around the glass; the window itself shows the interior behind it.
      draw::FillImageShaded(img, SubQuad(q, 0.f, 1.f, 0.f, 0.1f), face);
      draw::FillImageShaded(img, SubQuad(q, 0.f, 1.f, 0.9f, 1.f), face);
      draw::FillImageShaded(img, SubQuad(q, 0.f, 0.08f, 0.1f, 0.9f), face);
      draw::FillImageShaded(img, SubQuad(q, 0.86f, 1.f, 0.1f, 0.9f), face);
    } else {
      draw::FillImageShaded(img, quad, face);
    }
    if (wood) {
      draw::PolylineImage(img, SubQuad(q, 0.1f, 0.9f, 0.08f, 0.92f), Scale(outer, 0.72f), 2.f, true);
      draw::PolylineImage(img, SubQuad(q, 0.12f, 0.88f, 0.1f, 0.9f), Scale(outer, 1.12f), 1.f, true);
    }
    if (glass_window) {
      draw::FillImage(img, SubQuad(q, 0.08f, 0.86f, 0.1f, 0.9f), V3(18, 18, 22), 0.5f);
      draw::FillImage(img, {QuadAt(q, 0.15f, 0.12f), QuadAt(q, 0.3f, 0.12f), QuadAt(q, 0.18f, 0.88f), QuadAt(q, 0.1f, 0.88f)},
                      V3(255, 255, 255), 0.06f);
      draw::PolylineImage(img, SubQuad(q, 0.08f, 0.86f, 0.1f, 0.9f), V3(30, 30, 34), 2.f, true);
    }
    draw::PolylineImage(img, quad, Scale(outer, 0.75f), 1.5f, true);
    // Handle near the free edge.
    const float hu = glass_window ? 0.93f : 0.9f;
    const V3 metal = wood ? V3(200, 190, 160) : V3(150, 152, 158);
    if (wood) {
      const cv::Point2f k = QuadAt(q, hu, 0.5f);
      draw::FillImage(img, draw::Ellipse(k.x, k.y, 5, 5), metal);
    } else {
      draw::LineImage(img, QuadAt(q, hu, glass_window ? 0.3f : 0.32f), QuadAt(q, hu, glass_window ? 0.7f : 0.62f), metal, 7.f);
      draw::LineImage(img, QuadAt(q, hu - 0.01f, 0.33f), QuadAt(q, hu - 0.01f, 0.6f), V3(220, 222, 226), 2.f);
    }
  } else {
    // The inner face (door bins of the fridge) once the door has swung past square.
    draw::FillImageShaded(img, quad, Shading::Linear(inner, 0, (q[0].y + q[3].y) / 2, (q[3].y - q[0].y) / 2, 0.1f));
    if (!wood && !glass_window)
      for (float v : {0.3f, 0.55f, 0.8f}) draw::FillImage(img, SubQuad(q, 0.1f, 0.9f, v, v + 0.06f), Scale(inner, 0.82f));
    draw::PolylineImage(img, quad, Scale(inner, 0.7f), 1.5f, true);
  }
  // Door thickness along the free edge while it is swinging.
  const float th = std::min(10.f, 0.06f * std::abs(q[1].x - q[0].x) + 3.f);
  draw::FillImage(img, {q[1], q[1] + cv::Point2f(outside ? th : -th, 0), q[2] + cv::Point2f(outside ? th : -th, 0), q[2]},
                  Scale(outer, 0.8f));
}


}  // namespace concepttree::sim::paint
