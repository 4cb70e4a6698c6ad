// Scene geometry: where everything is in the side-camera image for a symbolic state
// (the decision frame, arm at its observation pose) and for every frame of a skill
// (kSkillFrames = 100 at 10 Hz: the arm enters, doors swing, objects are carried, vessels
// tilt and pour, the microwave runs). The first 50 frames are the skill's window. The renderer draws a ScenePose; the concept rules judge it.
//
//   SceneModel model(TaskId::kHeatBread, variation);
//   ScenePose rest = model.RestPose(state);                       // decision frame
//   ASSIGN_OR_RETURN(State next, state.Apply(skill));
//   for (int f = 0; f < kWindowFrames; ++f)
//     ScenePose p = model.WindowPose(state, skill, next, f);      // f = 0 is `rest`
//
// Coordinates are image pixels of the 1280x720 frame before the camera shift (x right,
// y down). Every task object stays inside the centre square x in [280, 1000).
//
// Thread-safety: SceneModel is immutable after construction; const methods are safe to
// call concurrently.
#pragma once

#include <array>
#include <optional>
#include <string_view>
#include <vector>

#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include <opencv2/core.hpp>

namespace concepttree::sim {

enum class ItemKind : uint8_t {
  // Fruits-Snacks
  kMango, kLemon, kOrange, kCheezIt, kJellO, kElongatedRed, kElongatedYellow,
  // Heat-Bread
  kBread, kPlate,
  // Cola
  kIceCup, kColaCan, kMilk, kStraw, kBin,
  // Coffee
  kFunnel, kPot, kKettle, kGooseneck, kCup, kCoffeeCup, kPowderDish,
  // any task
  kDistractor,
};
inline constexpr int kNumItemKinds = static_cast<int>(ItemKind::kDistractor) + 1;
std::string_view ItemName(ItemKind kind);

struct ItemPose {
  ItemKind kind = ItemKind::kDistractor;
  Place place = Place::kCounter;  // what supports it; kGripper while carried
  cv::Point2f base;               // bottom centre, image pixels
  float scale = 1.f;              // perspective size factor
  float tilt_deg = 0.f;           // rotation about `pivot`; > 0 turns the left side down
  cv::Point2f pivot;              // rotation centre (the grasp point while carried)
  Contents contents;              // liquid in a vessel
  float load = 0.f;               // kind-specific: funnel (FunnelLoad as a number), powder in the dish
  int style = 0;                  // look variant (distractor category, elongated object shape)
  cv::Vec3b colour{0, 0, 0};      // distractor colour (RGB)
  float depth = 0.f;              // draw order among counter objects (larger = nearer, drawn later)
};

// The arm in the image plane: shoulder fixed on the base, two links to the wrist, a hand
// pointing along hand_deg (0 = straight down, +90 = to the left).
struct ArmPose {
  cv::Point2f wrist;
  float hand_deg = 0.f;
  float grip = 1.f;  // finger opening: 0 closed, 1 open
};

// One arm link (or the hand) as a capsule, for drawing and for occlusion tests.
struct Capsule {
  cv::Point2f a, b;
  float radius = 0.f;
};

struct MicrowavePanel {
  MicrowaveDisplay display = MicrowaveDisplay::kClock;
  float seconds_left = 0.f;  // shown while heating
  float knob_deg = 0.f;      // timer knob (the "switch")
  bool lit = false;          // interior lamp while heating
};

// A stream from a tilted vessel (water, coffee, cola) or the powder dish.
struct PourStream {
  bool on = false;
  cv::Point2f from, to;
  Liquid liquid = Liquid::kWater;
  bool powder = false;
  ItemKind source = ItemKind::kDistractor;  // the tipped vessel
  ItemKind target = ItemKind::kDistractor;  // what receives the stream
};

struct ScenePose {
  TaskId task = TaskId::kFruitsSnacks;
  // Door openness, 0 closed .. 1 fully open (about 100 degrees).
  float fridge_door = 0.f;
  float cabinet_door = 0.f;
  float microwave_door = 0.f;
  MicrowavePanel microwave;
  std::vector<ItemPose> items;
  ArmPose arm;
  PourStream stream;

  const ItemPose* Find(ItemKind kind) const;  // first item of that kind, nullptr if none
  ItemPose* Find(ItemKind kind);
};

// Fixed appliance geometry of a task's scene (after the per-episode placement).
struct Door {
  float hinge_x = 0.f;  // x of the hinge edge
  float width = 0.f;    // signed: > 0 the door extends right of the hinge (left hinge)
  float top = 0.f, bottom = 0.f;
  // The door's outline at `openness`: hinge top, free top, free bottom, hinge bottom.
  std::array<cv::Point2f, 4> Quad(float openness) const;
  cv::Point2f Handle(float openness) const;  // where the gripper takes it
};

struct SceneLayout {
  TaskId task = TaskId::kFruitsSnacks;
  float counter_back_y = 470.f;   // back edge of the counter top (meets the wall)
  float counter_front_y = 612.f;  // front edge
  std::optional<cv::Rect2f> fridge, cabinet, microwave;  // appliance bodies
  std::optional<Door> fridge_door, cabinet_door, microwave_door;
  cv::Rect2f fridge_interior, cabinet_interior, microwave_interior;
  std::vector<float> fridge_shelves, cabinet_shelves;  // shelf y (the top of each board)
  cv::Rect2f microwave_window, microwave_panel;
  cv::Point2f microwave_knob, microwave_display;  // centres
  cv::Point2f arm_base;      // bottom of the robot's base column
  cv::Point2f arm_shoulder;  // first pitch joint
  float upper_arm = 330.f, forearm = 320.f, hand = 92.f;
  ArmPose rest_arm;          // the observation pose
};

// The arm's capsules (base column, upper arm, forearm, hand, fingers) for a pose.
std::vector<Capsule> ArmCapsules(const SceneLayout& layout, const ArmPose& arm);
// Elbow position (inverse kinematics, elbow up) and the fingertip point.
cv::Point2f ArmElbow(const SceneLayout& layout, const ArmPose& arm);
cv::Point2f ArmFingertip(const SceneLayout& layout, const ArmPose& arm);

// Axis-aligned extent of an item in the image (for occlusion tests and shadows).
cv::Rect2f ItemBounds(const ItemPose& item);
// Fraction (0..1) of the item's extent covered by the arm.
float ArmOcclusion(const SceneLayout& layout, const ScenePose& pose, const ItemPose& item);

// Candidate distractor spots on the counter, per split (test spots differ from train).
std::vector<cv::Point2f> DistractorSpots(TaskId task, Split split);

// Where frame `frame` of a skill falls on the 0..49 script clock the choreography is
// written on: frames 0..49 (the window) cover 0..16, frames 50..99 cover 16..49.
float SkillScriptTime(int frame);

class SceneModel {
 public:
  SceneModel(TaskId task, const Variation& variation);

  TaskId task() const { return layout_.task; }
  const SceneLayout& layout() const { return layout_; }
  const Variation& variation() const { return variation_; }

  // The decision frame: the arm at its observation pose, nothing moving.
  ScenePose RestPose(const State& state) const;
  // Frame `frame` (0..kSkillFrames-1) of `skill`, which takes `before` to `after`.
  // Frame 0 equals RestPose(before). The window (frames 0..49) shows the approach and the
  // grasp; the effects come after it, and by frame 99 they are in place and the arm is on
  // its way back.
  ScenePose WindowPose(const State& before, std::string_view skill, const State& after, int frame) const;

 private:
  cv::Point2f Counter(ItemKind kind, cv::Point2f nominal) const;  // nominal + placement jitter
  ItemPose MakeItem(ItemKind kind, Place place, cv::Point2f base) const;
  SceneLayout layout_;
  Variation variation_;
};

}  // namespace concepttree::sim
