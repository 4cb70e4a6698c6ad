// The scene model's shared geometry, for scene.cc (rest poses) and scene_motion.cc (the
// skills' choreography): easing, item sizes and grasp points, spouts and mouths, the arm's
// key-framed track. Internal to common/sim.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "common/sim/scene.h"

namespace concepttree::sim::scene_geometry {

inline constexpr float kPi = 3.14159265358979f;
inline constexpr float kDoorFullDeg = 90.f;
inline constexpr float kDoorPerspective = 0.25f;  // how far an open door's free edge swings past the hinge
inline constexpr float kDoorGrow = 0.07f;         // the free edge nears the camera and looks taller

inline float Deg2Rad(float d) { return d * kPi / 180.f; }
inline float Clamp01(float x) { return std::clamp(x, 0.f, 1.f); }
inline float Smooth(float t) {
  t = Clamp01(t);
  return t * t * (3.f - 2.f * t);
}
inline float Lerp(float a, float b, float t) { return a + (b - a) * t; }
inline cv::Point2f Lerp(cv::Point2f a, cv::Point2f b, float t) { return a + (b - a) * t; }
// Progress of frame f through [f0, f1], eased.
inline float Phase(float f, float f0, float f1) { return Smooth((f - f0) / std::max(1e-3f, f1 - f0)); }

// Unscaled size of each item kind (width, height) in pixels: what the bounds, the
// occlusion test and the renderer agree on.
inline cv::Size2f BaseSize(ItemKind k, int style) {
  switch (k) {
    case ItemKind::kMango: return {52, 42};
    case ItemKind::kLemon: return {48, 38};
    case ItemKind::kOrange: return {46, 46};
    case ItemKind::kCheezIt: return {50, 64};
    case ItemKind::kJellO: return {48, 36};
    case ItemKind::kElongatedRed:
    case ItemKind::kElongatedYellow: return {112, 22};
    case ItemKind::kBread: return {88, 46};
    case ItemKind::kPlate: return {150, 22};
    case ItemKind::kIceCup: return {44, 58};
    case ItemKind::kColaCan: return {30, 56};
    case ItemKind::kMilk: return {42, 98};
    case ItemKind::kStraw: return {6, 86};
    case ItemKind::kBin: return {112, 78};
    case ItemKind::kFunnel: return {78, 54};
    case ItemKind::kPot: return {86, 96};
    case ItemKind::kKettle: return {124, 122};
    case ItemKind::kGooseneck: return {112, 92};
    case ItemKind::kCup: return {46, 58};
    case ItemKind::kCoffeeCup: return {62, 50};
    case ItemKind::kPowderDish: return {72, 30};
    case ItemKind::kDistractor:
      switch (static_cast<DistractorCategory>(style)) {
        case DistractorCategory::kBlueBlock: return {44, 44};
        case DistractorCategory::kSaltShaker: return {28, 62};
        case DistractorCategory::kPottedPlant: return {56, 80};
        case DistractorCategory::kTapeRoll: return {54, 30};
        case DistractorCategory::kPurpleVase: return {40, 84};
        case DistractorCategory::kTealTin: return {52, 42};
        case DistractorCategory::kRubberDuck: return {50, 46};
        case DistractorCategory::kBookStack: return {84, 40};
      }
      return {40, 40};
  }
  return {40, 40};
}

// Where the gripper takes an item, in local coordinates (x right, y up from the base).
inline cv::Point2f GraspLocal(ItemKind k, int style) {
  const cv::Size2f s = BaseSize(k, style);
  switch (k) {
    case ItemKind::kPlate: return {0, 12};
    case ItemKind::kPowderDish: return {0, 18};
    case ItemKind::kKettle: return {0, 106};    // the lid knob
    case ItemKind::kGooseneck: return {4, 64};  // the lid knob
    case ItemKind::kFunnel: return {0, 44};
    case ItemKind::kPot: return {0, 80};        // the collar
    case ItemKind::kStraw: return {0, 43};
    case ItemKind::kBread: return {0, 40};
    default: return {0, s.height * 0.7f};
  }
}

// Spout (pouring lip) in local coordinates (x right, y up from the base centre, unscaled);
// every vessel pours to its left.
inline cv::Point2f Spout(ItemKind k) {
  switch (k) {
    case ItemKind::kGooseneck: return {-56, 80};
    case ItemKind::kKettle: return {-60, 96};
    case ItemKind::kPot: return {-40, 92};
    case ItemKind::kColaCan: return {-11, 56};
    case ItemKind::kPowderDish: return {-34, 26};
    default: return {0, BaseSize(k, 0).height};
  }
}

// Mouth (where a stream should land) of a receiving container, local coordinates.
inline cv::Point2f Mouth(ItemKind k) {
  switch (k) {
    case ItemKind::kFunnel: return {0, 52};
    case ItemKind::kGooseneck: return {10, 80};
    default: return {0, BaseSize(k, 0).height};
  }
}

inline float PourAngle(ItemKind k) {
  switch (k) {
    case ItemKind::kGooseneck: return 48.f;
    case ItemKind::kKettle: return 55.f;
    case ItemKind::kPot: return 62.f;
    case ItemKind::kColaCan: return 105.f;
    case ItemKind::kPowderDish: return 80.f;
    default: return 60.f;
  }
}

inline cv::Point2f Local(const ItemPose& it, cv::Point2f local) {
  // Unrotated image position of a local point, then the tilt about the pivot.
  cv::Point2f p(it.base.x + it.scale * local.x, it.base.y - it.scale * local.y);
  if (it.tilt_deg == 0.f) return p;
  const float a = Deg2Rad(it.tilt_deg), c = std::cos(a), s = std::sin(a);
  const cv::Point2f d = p - it.pivot;
  return it.pivot + cv::Point2f(c * d.x + s * d.y, -s * d.x + c * d.y);
}

inline float PerspectiveScale(float y) { return 0.84f + 0.34f * Clamp01((y - 470.f) / 142.f); }

inline std::optional<ItemKind> ArgItem(const std::string& a) {
  if (a == "mango") return ItemKind::kMango;
  if (a == "lemon") return ItemKind::kLemon;
  if (a == "orange") return ItemKind::kOrange;
  if (a == "cheezit") return ItemKind::kCheezIt;
  if (a == "jello") return ItemKind::kJellO;
  if (a == "bread") return ItemKind::kBread;
  if (a == "plate") return ItemKind::kPlate;
  if (a == "ice_cup") return ItemKind::kIceCup;
  if (a == "cola") return ItemKind::kColaCan;
  if (a == "milk") return ItemKind::kMilk;
  if (a == "straw") return ItemKind::kStraw;
  if (a == "bin") return ItemKind::kBin;
  if (a == "funnel") return ItemKind::kFunnel;
  if (a == "pot") return ItemKind::kPot;
  if (a == "kettle") return ItemKind::kKettle;
  if (a == "gooseneck_kettle") return ItemKind::kGooseneck;
  if (a == "cup") return ItemKind::kCup;
  if (a == "coffee_cup") return ItemKind::kCoffeeCup;
  if (a == "coffee_powder") return ItemKind::kPowderDish;
  return std::nullopt;
}

// Piecewise eased interpolation of the fingertip, hand angle and grip between keys.
struct ArmKey {
  float frame;
  cv::Point2f tip;
  float hand_deg;
  float grip;
};

struct ArmTrack {
  std::vector<ArmKey> keys;
  void Add(float frame, cv::Point2f tip, float hand_deg, float grip) { keys.push_back({frame, tip, hand_deg, grip}); }
  ArmKey At(float f) const {
    if (f <= keys.front().frame) return keys.front();
    for (size_t i = 1; i < keys.size(); ++i) {
      if (f <= keys[i].frame) {
        const ArmKey& a = keys[i - 1];
        const ArmKey& b = keys[i];
        const float t = Smooth((f - a.frame) / std::max(1e-3f, b.frame - a.frame));
        return {f, Lerp(a.tip, b.tip, t), Lerp(a.hand_deg, b.hand_deg, t), Lerp(a.grip, b.grip, t)};
      }
    }
    return keys.back();
  }
};

inline cv::Point2f HandDir(float hand_deg) {
  const float h = Deg2Rad(hand_deg);
  return {-std::sin(h), std::cos(h)};
}

inline ArmPose PoseFromTip(const SceneLayout& L, const ArmKey& k) {
  ArmPose a;
  a.hand_deg = k.hand_deg;
  a.grip = k.grip;
  a.wrist = k.tip - HandDir(k.hand_deg) * L.hand;
  return a;
}

inline ArmKey RestKey(const SceneLayout& L, float frame) {
  return {frame, ArmFingertip(L, L.rest_arm), L.rest_arm.hand_deg, L.rest_arm.grip};
}

// Grasp point (where the fingertips close) of an item at rest.
inline cv::Point2f GraspPoint(const ItemPose& it) { return Local(it, GraspLocal(it.kind, it.style)); }

inline bool IsInside(Place p) { return p == Place::kFridge || p == Place::kCabinet || p == Place::kMicrowave; }


}  // namespace concepttree::sim::scene_geometry
