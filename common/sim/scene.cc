#include "common/sim/scene.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace concepttree::sim {
namespace {

constexpr float kPi = 3.14159265358979f;
constexpr float kDoorFullDeg = 90.f;
constexpr float kDoorPerspective = 0.25f;  // how far an open door's free edge swings past the hinge
constexpr float kDoorGrow = 0.07f;         // the free edge nears the camera and looks taller

float Deg2Rad(float d) { return d * kPi / 180.f; }
float Clamp01(float x) { return std::clamp(x, 0.f, 1.f); }
float Smooth(float t) {
  t = Clamp01(t);
  return t * t * (3.f - 2.f * t);
}
float Lerp(float a, float b, float t) { return a + (b - a) * t; }
cv::Point2f Lerp(cv::Point2f a, cv::Point2f b, float t) { return a + (b - a) * t; }
// Progress of frame f through [f0, f1], eased.
float Phase(float f, float f0, float f1) { return Smooth((f - f0) / std::max(1e-3f, f1 - f0)); }

// Unscaled size of each item kind (width, height) in pixels: what the bounds, the
// occlusion test and the renderer agree on.
cv::Size2f BaseSize(ItemKind k, int style) {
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
cv::Point2f GraspLocal(ItemKind k, int style) {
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
cv::Point2f Spout(ItemKind k) {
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
cv::Point2f Mouth(ItemKind k) {
  switch (k) {
    case ItemKind::kFunnel: return {0, 52};
    case ItemKind::kGooseneck: return {10, 80};
    default: return {0, BaseSize(k, 0).height};
  }
}

float PourAngle(ItemKind k) {
  switch (k) {
    case ItemKind::kGooseneck: return 48.f;
    case ItemKind::kKettle: return 55.f;
    case ItemKind::kPot: return 62.f;
    case ItemKind::kColaCan: return 105.f;
    case ItemKind::kPowderDish: return 80.f;
    default: return 60.f;
  }
}

cv::Point2f Local(const ItemPose& it, cv::Point2f local) {
  // Unrotated image position of a local point, then the tilt about the pivot.
  cv::Point2f p(it.base.x + it.scale * local.x, it.base.y - it.scale * local.y);
  if (it.tilt_deg == 0.f) return p;
  const float a = Deg2Rad(it.tilt_deg), c = std::cos(a), s = std::sin(a);
  const cv::Point2f d = p - it.pivot;
  return it.pivot + cv::Point2f(c * d.x + s * d.y, -s * d.x + c * d.y);
}

float PerspectiveScale(float y) { return 0.84f + 0.34f * Clamp01((y - 470.f) / 142.f); }

std::optional<ItemKind> ArgItem(const std::string& a) {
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

cv::Point2f HandDir(float hand_deg) {
  const float h = Deg2Rad(hand_deg);
  return {-std::sin(h), std::cos(h)};
}

ArmPose PoseFromTip(const SceneLayout& L, const ArmKey& k) {
  ArmPose a;
  a.hand_deg = k.hand_deg;
  a.grip = k.grip;
  a.wrist = k.tip - HandDir(k.hand_deg) * L.hand;
  return a;
}

ArmKey RestKey(const SceneLayout& L, float frame) {
  return {frame, ArmFingertip(L, L.rest_arm), L.rest_arm.hand_deg, L.rest_arm.grip};
}

// Grasp point (where the fingertips close) of an item at rest.
cv::Point2f GraspPoint(const ItemPose& it) { return Local(it, GraspLocal(it.kind, it.style)); }

bool IsInside(Place p) { return p == Place::kFridge || p == Place::kCabinet || p == Place::kMicrowave; }

}  // namespace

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

float SkillScriptTime(int frame) {
  // The window (frames 0..49) plays script time 0..16: the arm leaves the observation pose,
  // approaches, and its fingers close on the handle, knob or object by the last frame. The
  // rest of the skill (frames 50..99) plays 16..49: the pull, carry or pour and the return.
  constexpr float kWindowScriptEnd = 16.f;
  constexpr float kScriptEnd = 49.f;
  if (frame <= 0) return 0.f;
  if (frame >= kSkillFrames - 1) return kScriptEnd;
  if (frame < kWindowFrames) return static_cast<float>(frame) * kWindowScriptEnd / kWindowFrames;
  return kWindowScriptEnd + static_cast<float>(frame - kWindowFrames) * (kScriptEnd - kWindowScriptEnd) /
                                static_cast<float>(kSkillFrames - 1 - kWindowFrames);
}

ScenePose SceneModel::WindowPose(const State& before, std::string_view skill, const State& after, int frame) const {
  const SceneLayout& L = layout_;
  ScenePose p0 = RestPose(before);
  if (frame <= 0) return p0;
  const ScenePose p1 = RestPose(after);
  // The choreography below is written on a 0..49 script clock; SkillScriptTime maps the
  // skill's frame (0..kSkillFrames-1) onto it.
  const float f = SkillScriptTime(frame);
  auto call = ParseSkill(skill);
  if (!call.ok()) return p0;
  const std::string& verb = call->verb;
  ScenePose p = p0;
  ArmTrack track;
  track.keys.push_back(RestKey(L, 0));
  track.keys.push_back(RestKey(L, 2));
  const ArmKey rest = RestKey(L, 0);
  auto retreat_to = [&](cv::Point2f from, float frac) { return Lerp(from, rest.tip, frac); };

  if (verb == "open" || verb == "close") {
    const std::string& what = call->args[0];
    const Door* door = nullptr;
    float* value = nullptr;
    float v0 = 0, v1 = 0;
    if (what == "fridge") door = &*L.fridge_door, value = &p.fridge_door, v0 = p0.fridge_door, v1 = p1.fridge_door;
    if (what == "cabinet") door = &*L.cabinet_door, value = &p.cabinet_door, v0 = p0.cabinet_door, v1 = p1.cabinet_door;
    if (what == "microwave")
      door = &*L.microwave_door, value = &p.microwave_door, v0 = p0.microwave_door, v1 = p1.microwave_door;
    if (door == nullptr || value == nullptr) return p0;
    const bool opening = v1 > v0;
    const float hand = 80.f;
    // Opening: pull the handle to about half open, let go, the door swings on.
    // Closing: push the free edge most of the way, the door falls shut.
    const float mid = opening ? 0.55f : 0.18f;
    float v = v0;
    if (f >= 15) v = Lerp(v0, mid, Phase(f, 15, 27));
    if (f >= 27) v = Lerp(mid, v1, Phase(f, 27, 34));
    *value = v;
    const cv::Point2f grab = door->Handle(v0) + cv::Point2f(opening ? 4.f : 10.f, 0.f);
    track.Add(13, grab, hand, opening ? 1.f : 0.3f);
    track.Add(15, grab, hand, opening ? 0.2f : 0.3f);
    if (f > 15 && f <= 27) {
      // Follow the handle while pulling / pushing.
      const cv::Point2f h = door->Handle(v) + cv::Point2f(opening ? 4.f : 10.f, 0.f);
      track.keys.clear();
      track.Add(0, h, hand, opening ? 0.2f : 0.3f);
    } else {
      const cv::Point2f let_go = door->Handle(mid) + cv::Point2f(opening ? 4.f : 10.f, 0.f);
      track.Add(27, let_go, hand, opening ? 0.2f : 0.3f);
      track.Add(30, let_go + cv::Point2f(30, -10), hand, 1.f);
      track.Add(49, retreat_to(let_go + cv::Point2f(30, -10), 0.55f), 40.f, 0.8f);
    }
    // The display clears as soon as the door opens (Heat-Bread).
    if (what == "microwave" && opening && v > 0.02f) p.microwave.display = MicrowaveDisplay::kClock;
  } else if (verb == "set") {
    const cv::Point2f knob = L.microwave_knob + cv::Point2f(4, 0);
    track.Add(13, knob, 88.f, 0.9f);
    track.Add(15, knob, 88.f, 0.2f);
    track.Add(20, knob, 120.f, 0.2f);
    track.Add(22, knob + cv::Point2f(20, -6), 88.f, 0.9f);
    track.Add(49, retreat_to(knob + cv::Point2f(20, -6), 0.6f), 40.f, 0.8f);
    p.microwave.knob_deg = f < 15 ? 0.f : f < 20 ? 120.f * Phase(f, 15, 20) : 120.f * (1.f - Phase(f, 20, 46));
    if (f >= 20 && f < 46) {
      p.microwave.display = MicrowaveDisplay::kHeating;
      p.microwave.seconds_left = 30.f * (46.f - f) / 26.f;
      p.microwave.lit = true;
    } else if (f >= 46) {
      p.microwave.display = p1.microwave.display;
    }
  } else if (verb == "move") {
    const auto kind = ArgItem(call->args[0]);
    ItemPose* item = kind ? p.Find(*kind) : nullptr;
    const ItemPose* target = kind ? p1.Find(*kind) : nullptr;
    if (item == nullptr || target == nullptr) return p0;
    const ItemPose start = *item;
    const cv::Point2f g0 = GraspPoint(start);
    const cv::Point2f g1 = GraspPoint(*target);
    const bool into = IsInside(target->place) || IsInside(start.place);
    const float hand0 = IsInside(start.place) ? 70.f : 12.f;
    const float hand1 = IsInside(target->place) ? 70.f : 12.f;
    // Into / out of an appliance the hand comes in from the front right; on the counter
    // from above.
    auto entry = [&](cv::Point2f g, Place place) {
      if (!IsInside(place)) return g + cv::Point2f(0, -70);
      return g + cv::Point2f(std::clamp((L.arm_shoulder.x - g.x) * 0.2f, 40.f, 110.f), -18.f);
    };
    const cv::Point2f lift0 = entry(g0, start.place);
    const cv::Point2f lift1 = entry(g1, target->place);
    track.Add(11, lift0, hand0, 1.f);
    track.Add(15, g0, hand0, 1.f);
    track.Add(17, g0, hand0, 0.25f);
    track.Add(21, lift0, hand0, 0.25f);
    track.Add(30, lift1, hand1, 0.25f);
    track.Add(34, g1, hand1, 0.25f);
    track.Add(36, g1, hand1, 1.f);
    track.Add(40, lift1, hand1, 1.f);
    track.Add(49, retreat_to(lift1, into ? 0.5f : 0.6f), 40.f, 0.8f);
    if (f >= 16 && f < 35) {
      // Carried: hangs from the fingertips; a straw is turned upright on the way.
      const cv::Point2f tip = track.At(f).tip;
      item->place = Place::kGripper;
      const float t = Phase(f, 16, 34);
      item->scale = Lerp(start.scale, target->scale, t);
      item->tilt_deg = Lerp(start.tilt_deg, target->tilt_deg, t);
      ItemPose upright = start;
      upright.tilt_deg = 0.f;
      upright.scale = item->scale;
      upright.base = {0, 0};
      upright.pivot = {0, 0};
      const cv::Point2f grasp_local = GraspPoint(upright);
      item->base = tip - grasp_local;
      item->pivot = tip;
      item->depth = 1e6f;
    } else if (f >= 35) {
      *item = *target;
    }
  } else if (verb == "pour" || verb == "pour_preheat") {
    const auto src_kind = ArgItem(call->args[0]);
    const auto dst_kind = ArgItem(call->args.size() > 1 ? call->args[1] : "");
    ItemPose* src = src_kind ? p.Find(*src_kind) : nullptr;
    ItemPose* dst = dst_kind ? p.Find(*dst_kind) : nullptr;
    const ItemPose* src1 = src_kind ? p1.Find(*src_kind) : nullptr;
    const ItemPose* dst1 = dst_kind ? p1.Find(*dst_kind) : nullptr;
    if (!src || !dst || !src1 || !dst1) return p0;
    const ItemPose start = *src;
    const cv::Point2f g0 = GraspPoint(start);
    const float angle = PourAngle(start.kind);
    // Where the lip must be: above the receiving mouth.
    const float gap = start.kind == ItemKind::kPowderDish ? 26.f : 34.f;
    const cv::Point2f mouth = Local(*dst, Mouth(dst->kind)) + cv::Point2f(0, -gap);
    // Pivot position that puts the rotated spout on `mouth`.
    const cv::Point2f spout0 = cv::Point2f(start.base.x + start.scale * Spout(start.kind).x,
                                           start.base.y - start.scale * Spout(start.kind).y) - g0;
    const float a = Deg2Rad(angle), c = std::cos(a), s = std::sin(a);
    const cv::Point2f spout_rot(c * spout0.x + s * spout0.y, -s * spout0.x + c * spout0.y);
    const cv::Point2f pour_tip = mouth - spout_rot;
    const cv::Point2f pre_tip = pour_tip + cv::Point2f(20, -10);
    const cv::Point2f lift0 = g0 + cv::Point2f(0, -60);
    track.Add(11, lift0, 10.f, 1.f);
    track.Add(15, g0, 10.f, 1.f);
    track.Add(17, g0, 10.f, 0.3f);
    track.Add(23, pre_tip, 10.f, 0.3f);
    track.Add(27, pour_tip, 10.f + angle * 0.5f, 0.3f);
    track.Add(37, pour_tip, 10.f + angle * 0.5f, 0.3f);
    track.Add(41, pre_tip, 10.f, 0.3f);
    track.Add(45, g0, 10.f, 0.3f);
    track.Add(47, g0, 10.f, 1.f);
    track.Add(49, lift0 + cv::Point2f(30, -20), 20.f, 0.9f);
    float tilt = 0.f;
    if (f >= 23 && f < 27) tilt = angle * Phase(f, 23, 27);
    if (f >= 27 && f < 37) tilt = angle;
    if (f >= 37 && f < 41) tilt = angle * (1.f - Phase(f, 37, 41));
    if (f >= 17 && f < 46) {
      const cv::Point2f tip = track.At(f).tip;
      src->place = Place::kGripper;
      src->base = start.base + (tip - g0);
      src->pivot = tip;
      src->tilt_deg = tilt;
      src->depth = 1e6f;
    }
    // Transfer between frames 28 and 38; the stream runs while the vessel is tipped.
    const float t = Phase(f, 28, 38);
    if (f >= 28) {
      src->contents.level = Lerp(start.contents.level, src1->contents.level, t);
      src->load = Lerp(start.load, src1->load, t);
      dst->contents.liquid = dst1->contents.liquid;
      dst->contents.level = Lerp(p0.Find(*dst_kind)->contents.level, dst1->contents.level, t);
      if (f >= 38) {
        dst->load = dst1->load;
        dst->contents = dst1->contents;
      }
    }
    // Liquid poured into the funnel arrives in the pot below it.
    if (dst->kind == ItemKind::kFunnel) {
      ItemPose* pot = p.Find(ItemKind::kPot);
      const ItemPose* pot0 = p0.Find(ItemKind::kPot);
      const ItemPose* pot1 = p1.Find(ItemKind::kPot);
      if (pot && pot0 && pot1) {
        const float tp = Phase(f, 30, 44);
        pot->contents.liquid = pot1->contents.empty() ? pot0->contents.liquid : pot1->contents.liquid;
        pot->contents.level = Lerp(pot0->contents.level, pot1->contents.level, tp);
      }
      const float t_load = Phase(f, 28, 40);
      if (f >= 28) dst->load = t_load > 0.5f ? dst1->load : p0.Find(*dst_kind)->load;
    }
    if (f >= 27 && f < 38 && tilt > angle * 0.6f) {
      p.stream.on = true;
      p.stream.from = Local(*src, Spout(src->kind));
      p.stream.to = Local(*dst, Mouth(dst->kind));
      p.stream.liquid = src->kind == ItemKind::kPowderDish ? Liquid::kNone : start.contents.liquid;
      p.stream.powder = src->kind == ItemKind::kPowderDish;
      p.stream.source = src->kind;
      p.stream.target = dst->kind;
      if (src->kind == ItemKind::kPot) p.stream.liquid = start.contents.liquid;
    }
    if (f >= 46) *src = *src1;
  }
  p.arm = PoseFromTip(L, track.At(f));
  return p;
}

}  // namespace concepttree::sim
