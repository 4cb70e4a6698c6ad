#include "common/sim/scene.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/sim/scene_geometry.h"

namespace concepttree::sim {
using namespace scene_geometry;  // NOLINT: this file's own helpers, shared with scene_motion.cc

std::string_view ItemName(ItemKind kind) {
  switch (kind) {
    case ItemKind::kMango: return "mango";
    case ItemKind::kLemon: return "lemon";
    case ItemKind::kOrange: return "orange";
    case ItemKind::kCheezIt: return "cheezit";
    case ItemKind::kJellO: return "jello";
    case ItemKind::kElongatedRed: return "elongated_red";
    case ItemKind::kElongatedYellow: return "elongated_yellow";
    case ItemKind::kBread: return "bread";
    case ItemKind::kPlate: return "plate";
    case ItemKind::kIceCup: return "ice_cup";
    case ItemKind::kColaCan: return "cola";
    case ItemKind::kMilk: return "milk";
    case ItemKind::kStraw: return "straw";
    case ItemKind::kBin: return "bin";
    case ItemKind::kFunnel: return "funnel";
    case ItemKind::kPot: return "pot";
    case ItemKind::kKettle: return "kettle";
    case ItemKind::kGooseneck: return "gooseneck_kettle";
    case ItemKind::kCup: return "cup";
    case ItemKind::kCoffeeCup: return "coffee_cup";
    case ItemKind::kPowderDish: return "coffee_powder";
    case ItemKind::kDistractor: return "distractor";
  }
  return "?";
}

const ItemPose* ScenePose::Find(ItemKind kind) const {
  for (const auto& it : items)
    if (it.kind == kind) return &it;
  return nullptr;
}
ItemPose* ScenePose::Find(ItemKind kind) {
  for (auto& it : items)
    if (it.kind == kind) return &it;
  return nullptr;
}

std::array<cv::Point2f, 4> Door::Quad(float openness) const {
  const float th = Deg2Rad(kDoorFullDeg * Clamp01(openness));
  const float free_x = hinge_x + width * std::cos(th) - kDoorPerspective * width * std::sin(th);
  const float grow = kDoorGrow * (bottom - top) * std::sin(th);
  return {cv::Point2f(hinge_x, top), cv::Point2f(free_x, top - grow * 0.6f), cv::Point2f(free_x, bottom + grow),
          cv::Point2f(hinge_x, bottom)};
}

cv::Point2f Door::Handle(float openness) const {
  const auto q = Quad(openness);
  const cv::Point2f top = Lerp(q[0], q[1], 0.9f), bot = Lerp(q[3], q[2], 0.9f);
  return Lerp(top, bot, 0.45f);
}

cv::Point2f ArmElbow(const SceneLayout& L, const ArmPose& arm) {
  const cv::Point2f d = arm.wrist - L.arm_shoulder;
  float dist = std::sqrt(d.dot(d));
  const float lo = std::abs(L.upper_arm - L.forearm) + 1.f, hi = L.upper_arm + L.forearm - 0.5f;
  dist = std::clamp(dist, lo, hi);
  const float a = std::atan2(d.y, d.x);
  const float cb = (L.upper_arm * L.upper_arm + dist * dist - L.forearm * L.forearm) / (2.f * L.upper_arm * dist);
  const float b = std::acos(std::clamp(cb, -1.f, 1.f));
  return L.arm_shoulder + cv::Point2f(std::cos(a + b), std::sin(a + b)) * L.upper_arm;
}

cv::Point2f ArmFingertip(const SceneLayout& L, const ArmPose& arm) { return arm.wrist + HandDir(arm.hand_deg) * L.hand; }

std::vector<Capsule> ArmCapsules(const SceneLayout& L, const ArmPose& arm) {
  const cv::Point2f elbow = ArmElbow(L, arm);
  // The wrist the links actually reach (the target may be out of reach).
  cv::Point2f we = arm.wrist - elbow;
  const float n = std::sqrt(we.dot(we));
  const cv::Point2f wrist = n > 1e-3f ? elbow + we * (L.forearm / n) : arm.wrist;
  const cv::Point2f tip = wrist + HandDir(arm.hand_deg) * L.hand;
  return {{L.arm_base, L.arm_shoulder, 34.f},
          {L.arm_shoulder, elbow, 30.f},
          {elbow, wrist, 26.f},
          {wrist, Lerp(wrist, tip, 0.55f), 22.f},
          {Lerp(wrist, tip, 0.55f), tip, 12.f}};
}

cv::Rect2f ItemBounds(const ItemPose& it) {
  const cv::Size2f s = BaseSize(it.kind, it.style);
  float x0 = 1e9f, y0 = 1e9f, x1 = -1e9f, y1 = -1e9f;
  for (cv::Point2f c : {cv::Point2f(-s.width / 2, 0), cv::Point2f(s.width / 2, 0), cv::Point2f(-s.width / 2, s.height),
                        cv::Point2f(s.width / 2, s.height)}) {
    const cv::Point2f p = Local(it, c);
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

float ArmOcclusion(const SceneLayout& layout, const ScenePose& pose, const ItemPose& item) {
  if (item.place == Place::kGripper) return 0.f;  // held in front of the fingers
  const std::vector<Capsule> caps = ArmCapsules(layout, pose.arm);
  const cv::Rect2f b = ItemBounds(item);
  constexpr int kN = 6;
  int covered = 0;
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < kN; ++j) {
      const cv::Point2f p(b.x + b.width * (i + 0.5f) / kN, b.y + b.height * (j + 0.5f) / kN);
      for (const Capsule& c : caps) {
        const cv::Point2f ab = c.b - c.a;
        const float t = std::clamp((p - c.a).dot(ab) / std::max(1e-6f, ab.dot(ab)), 0.f, 1.f);
        const cv::Point2f q = c.a + ab * t - p;
        if (q.dot(q) <= c.radius * c.radius) {
          ++covered;
          break;
        }
      }
    }
  }
  return static_cast<float>(covered) / (kN * kN);
}

std::vector<cv::Point2f> DistractorSpots(TaskId task, Split split) {
  // Spots clear of every task object's placement range; back-row spots are drawn behind the
  // task objects, so a distractor never hides one at a decision frame.
  const bool test = split == Split::kTest;
  switch (task) {
    case TaskId::kFruitsSnacks:
      return test ? std::vector<cv::Point2f>{{452, 518}, {935, 528}, {745, 478}}
                  : std::vector<cv::Point2f>{{350, 528}, {800, 522}, {962, 604}};
    case TaskId::kHeatBread:
      return test ? std::vector<cv::Point2f>{{935, 560}, {500, 606}, {345, 604}}
                  : std::vector<cv::Point2f>{{420, 604}, {745, 505}, {885, 498}};
    case TaskId::kCola:
      return test ? std::vector<cv::Point2f>{{360, 606}, {735, 498}, {845, 496}}
                  : std::vector<cv::Point2f>{{640, 503}, {470, 500}, {940, 500}};
    case TaskId::kCoffee:
      return test ? std::vector<cv::Point2f>{{450, 500}, {600, 488}, {935, 604}}
                  : std::vector<cv::Point2f>{{340, 502}, {430, 505}, {935, 600}};
  }
  return {};
}

SceneModel::SceneModel(TaskId task, const Variation& variation) : variation_(variation) {
  SceneLayout& L = layout_;
  L.task = task;
  L.arm_base = {1112, 612};
  L.arm_shoulder = {1112, 430};
  L.upper_arm = 410.f;
  L.forearm = 400.f;
  L.hand = 90.f;
  L.rest_arm.wrist = {1150, 210};
  L.rest_arm.hand_deg = 10.f;
  L.rest_arm.grip = 0.6f;
  if (variation_.placement.size() < static_cast<size_t>(kNumItemKinds))
    variation_.placement.resize(kNumItemKinds, cv::Point2f(0, 0));

  auto fridge = [&]() {
    L.fridge = cv::Rect2f(292, 150, 230, 322);
    L.fridge_door = Door{292, 230, 150, 472};
    L.fridge_interior = cv::Rect2f(304, 162, 206, 300);
    L.fridge_shelves = {262, 362, 460};
  };
  switch (task) {
    case TaskId::kFruitsSnacks:
      fridge();
      L.cabinet = cv::Rect2f(768, 262, 220, 210);
      L.cabinet_door = Door{768, 220, 262, 472};
      L.cabinet_interior = cv::Rect2f(780, 274, 196, 188);
      L.cabinet_shelves = {368, 460};
      break;
    case TaskId::kHeatBread:
      L.microwave = cv::Rect2f(330, 268, 370, 204);
      L.microwave_door = Door{334, 258, 272, 468};
      L.microwave_interior = cv::Rect2f(346, 284, 238, 174);
      L.microwave_window = cv::Rect2f(356, 292, 206, 154);
      L.microwave_panel = cv::Rect2f(598, 280, 96, 180);
      L.microwave_display = {646, 308};
      L.microwave_knob = {646, 394};
      break;
    case TaskId::kCola:
      fridge();
      break;
    case TaskId::kCoffee:
      break;
  }
}

cv::Point2f SceneModel::Counter(ItemKind kind, cv::Point2f nominal) const {
  return nominal + variation_.placement[static_cast<size_t>(kind)];
}

ItemPose SceneModel::MakeItem(ItemKind kind, Place place, cv::Point2f base) const {
  ItemPose it;
  it.kind = kind;
  it.place = place;
  it.base = base;
  it.pivot = base;
  // The coffee things stand a little nearer the camera than the other tasks' objects.
  const float task_scale = layout_.task == TaskId::kCoffee ? 1.15f : 1.f;
  it.scale = (IsInside(place) ? 0.82f : PerspectiveScale(base.y)) * task_scale;
  it.depth = base.y;
  if (kind == ItemKind::kElongatedRed) it.style = variation_.elongated_red_style;
  if (kind == ItemKind::kElongatedYellow) it.style = variation_.elongated_yellow_style;
  return it;
}

// Long by design: places every item of a state in one pass, task by task; the placements read as
// one layout.
ScenePose SceneModel::RestPose(const State& state) const {
  const SceneLayout& L = layout_;
  ScenePose p;
  p.task = L.task;
  p.arm = L.rest_arm;
  auto add = [&](ItemKind k, Place place, cv::Point2f base) -> ItemPose& {
    p.items.push_back(MakeItem(k, place, base));
    return p.items.back();
  };
  switch (L.task) {
    case TaskId::kFruitsSnacks: {
      const auto& s = state.fruits_snacks();
      p.fridge_door = s.fridge_open ? 1.f : 0.f;
      p.cabinet_door = s.cabinet_open ? 1.f : 0.f;
      struct Spot {
        ItemKind kind;
        Place place;
        cv::Point2f counter, inside;
      };
      const Spot spots[] = {
          {ItemKind::kMango, s.mango, {570, 522}, {352, 362}},
          {ItemKind::kLemon, s.lemon, {642, 530}, {410, 362}},
          {ItemKind::kOrange, s.orange, {712, 520}, {466, 362}},
          {ItemKind::kCheezIt, s.cheezit, {598, 592}, {826, 460}},
          {ItemKind::kJellO, s.jello, {694, 596}, {912, 460}},
      };
      for (const Spot& sp : spots)
        add(sp.kind, sp.place, sp.place == Place::kCounter ? Counter(sp.kind, sp.counter) : sp.inside);
      add(ItemKind::kElongatedRed, Place::kCounter, Counter(ItemKind::kElongatedRed, {420, 598}));
      add(ItemKind::kElongatedYellow, Place::kCounter, Counter(ItemKind::kElongatedYellow, {858, 600}));
      break;
    }
    case TaskId::kHeatBread: {
      const auto& s = state.heat_bread();
      p.microwave_door = s.door_open ? 1.f : 0.f;
      p.microwave.display = s.display;
      ItemPose& plate = add(ItemKind::kPlate, Place::kCounter, Counter(ItemKind::kPlate, {832, 566}));
      const cv::Point2f plate_base = plate.base;
      const float plate_scale = plate.scale;
      cv::Point2f bread_base;
      if (s.bread == Place::kCounter) bread_base = Counter(ItemKind::kBread, {606, 592});
      if (s.bread == Place::kMicrowave) bread_base = {466, 450};
      if (s.bread == Place::kPlate) bread_base = plate_base + cv::Point2f(0, -10.f * plate_scale);
      ItemPose& bread = add(ItemKind::kBread, s.bread, bread_base);
      if (s.bread == Place::kPlate) bread.depth = plate_base.y + 0.5f, bread.scale = plate_scale;
      break;
    }
    case TaskId::kCola: {
      const auto& s = state.cola();
      p.fridge_door = s.fridge_open ? 1.f : 0.f;
      ItemPose& bin = add(ItemKind::kBin, Place::kCounter, Counter(ItemKind::kBin, {906, 604}));
      const cv::Point2f bin_base = bin.base;
      const float bin_scale = bin.scale;
      ItemPose& cup = add(ItemKind::kIceCup, s.ice_cup,
                          s.ice_cup == Place::kFridge ? cv::Point2f(408, 362) : Counter(ItemKind::kIceCup, {572, 566}));
      cup.contents = s.cup;
      const cv::Point2f cup_base = cup.base;
      const float cup_scale = cup.scale;
      ItemPose& can = add(ItemKind::kColaCan, s.cola,
                          s.cola == Place::kBin ? bin_base + cv::Point2f(-8, -10) : Counter(ItemKind::kColaCan, {690, 562}));
      can.contents = {Liquid::kCola, s.can_level};
      if (s.cola == Place::kBin) can.scale = bin_scale, can.tilt_deg = -12.f, can.pivot = can.base, can.depth = bin_base.y - 0.5f;
      add(ItemKind::kMilk, s.milk, s.milk == Place::kFridge ? cv::Point2f(440, 460) : Counter(ItemKind::kMilk, {782, 548}));
      if (s.straw == Place::kInCup) {
        ItemPose& straw = add(ItemKind::kStraw, Place::kInCup, cup_base + cv::Point2f(6, -4));
        straw.scale = cup_scale, straw.tilt_deg = -10.f, straw.pivot = straw.base, straw.depth = cup_base.y - 0.5f;
      } else {
        ItemPose& straw = add(ItemKind::kStraw, Place::kCounter, Counter(ItemKind::kStraw, {590, 606}));
        straw.tilt_deg = -90.f, straw.pivot = straw.base;  // lying, pointing right
        straw.base.x -= 40.f, straw.pivot = straw.base;
      }
      break;
    }
    case TaskId::kCoffee: {
      const auto& s = state.coffee();
      ItemPose& pot = add(ItemKind::kPot, Place::kCounter, Counter(ItemKind::kPot, {548, 562}));
      pot.contents = s.pot;
      const cv::Point2f pot_base = pot.base;
      const float pot_scale = pot.scale;
      cv::Point2f funnel_base = Counter(ItemKind::kFunnel, {662, 522});
      ItemPose& funnel = add(ItemKind::kFunnel, s.funnel, funnel_base);
      if (s.funnel == Place::kOnPot) {
        funnel.base = pot_base + cv::Point2f(0, -(BaseSize(ItemKind::kPot, 0).height - 8.f) * pot_scale);
        funnel.scale = pot_scale;
        funnel.pivot = funnel.base;
        funnel.depth = pot_base.y + 0.5f;
      }
      funnel.load = static_cast<float>(s.funnel_load);
      ItemPose& cup = add(ItemKind::kCup, Place::kCounter, Counter(ItemKind::kCup, {442, 592}));
      cup.contents = s.cup;
      ItemPose& mug = add(ItemKind::kCoffeeCup, Place::kCounter, Counter(ItemKind::kCoffeeCup, {348, 574}));
      mug.contents = s.coffee_cup;
      ItemPose& gn = add(ItemKind::kGooseneck, Place::kCounter, Counter(ItemKind::kGooseneck, {782, 552}));
      gn.contents = {Liquid::kWater, s.gooseneck_level};
      ItemPose& kettle = add(ItemKind::kKettle, Place::kCounter, Counter(ItemKind::kKettle, {896, 528}));
      kettle.contents = {Liquid::kWater, s.kettle_level};
      ItemPose& dish = add(ItemKind::kPowderDish, Place::kCounter, Counter(ItemKind::kPowderDish, {668, 604}));
      dish.load = s.powder_in_dish ? 1.f : 0.f;
      break;
    }
  }
  for (const Distractor& d : variation_.distractors) {
    ItemPose& it = add(ItemKind::kDistractor, Place::kCounter, d.base);
    it.style = static_cast<int>(d.category);
    it.colour = d.colour;
  }
  return p;
}

}  // namespace concepttree::sim
