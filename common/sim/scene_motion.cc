// The skills' choreography: frame f of a skill as a pose between the rest poses before and
// after it, one function per verb, on the 0..49 script clock of SkillScriptTime.
#include <algorithm>
#include <cmath>
#include <string>

#include "common/sim/scene.h"
#include "common/sim/scene_geometry.h"
#include "common/sim/task.h"

namespace concepttree::sim {
using namespace scene_geometry;  // NOLINT: the scene model's shared helpers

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

namespace {

// One frame of a skill being built: the layout, the rest poses before and after, the script
// time, the pose (starts as `p0`) and the arm's key frames.
struct Motion {
  const SceneLayout& L;
  const ScenePose& p0;
  const ScenePose& p1;
  float f;
  ScenePose& p;
  ArmTrack& track;
  // A point `frac` of the way from `from` back to the observation pose's fingertip.
  cv::Point2f RetreatTo(cv::Point2f from, float frac) const { return Lerp(from, RestKey(L, 0).tip, frac); }
};

// open / close: pull the handle to about half open and let go, or push the free edge shut.
// False when the scene has no such door.
bool DoorMotion(const Motion& m, const SkillCall& call) {
  const SceneLayout& L = m.L;
  const ScenePose& p0 = m.p0;
  const ScenePose& p1 = m.p1;
  const float f = m.f;
  ScenePose& p = m.p;
  ArmTrack& track = m.track;
  const std::string& what = call.args[0];
  const Door* door = nullptr;
  float* value = nullptr;
  float v0 = 0, v1 = 0;
  if (what == "fridge") door = &*L.fridge_door, value = &p.fridge_door, v0 = p0.fridge_door, v1 = p1.fridge_door;
  if (what == "cabinet") door = &*L.cabinet_door, value = &p.cabinet_door, v0 = p0.cabinet_door, v1 = p1.cabinet_door;
  if (what == "microwave")
    door = &*L.microwave_door, value = &p.microwave_door, v0 = p0.microwave_door, v1 = p1.microwave_door;
  if (door == nullptr || value == nullptr) return false;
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
    track.Add(49, m.RetreatTo(let_go + cv::Point2f(30, -10), 0.55f), 40.f, 0.8f);
  }
  // The display clears as soon as the door opens (Heat-Bread).
  if (what == "microwave" && opening && v > 0.02f) p.microwave.display = MicrowaveDisplay::kClock;
  return true;
}

// set(switch): turn the microwave knob; the display counts down while it heats.
void KnobMotion(const Motion& m) {
  const SceneLayout& L = m.L;
  const ScenePose& p1 = m.p1;
  const float f = m.f;
  ScenePose& p = m.p;
  ArmTrack& track = m.track;
  const cv::Point2f knob = L.microwave_knob + cv::Point2f(4, 0);
  track.Add(13, knob, 88.f, 0.9f);
  track.Add(15, knob, 88.f, 0.2f);
  track.Add(20, knob, 120.f, 0.2f);
  track.Add(22, knob + cv::Point2f(20, -6), 88.f, 0.9f);
  track.Add(49, m.RetreatTo(knob + cv::Point2f(20, -6), 0.6f), 40.f, 0.8f);
  p.microwave.knob_deg = f < 15 ? 0.f : f < 20 ? 120.f * Phase(f, 15, 20) : 120.f * (1.f - Phase(f, 20, 46));
  if (f >= 20 && f < 46) {
    p.microwave.display = MicrowaveDisplay::kHeating;
    p.microwave.seconds_left = 30.f * (46.f - f) / 26.f;
    p.microwave.lit = true;
  } else if (f >= 46) {
    p.microwave.display = p1.microwave.display;
  }
}

// move: lift the item, carry it hanging from the fingertips, put it down. False when the item
// is not in the scene.
bool MoveMotion(const Motion& m, const SkillCall& call) {
  const SceneLayout& L = m.L;
  const ScenePose& p1 = m.p1;
  const float f = m.f;
  ScenePose& p = m.p;
  ArmTrack& track = m.track;
  const auto kind = ArgItem(call.args[0]);
  ItemPose* item = kind ? p.Find(*kind) : nullptr;
  const ItemPose* target = kind ? p1.Find(*kind) : nullptr;
  if (item == nullptr || target == nullptr) return false;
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
  track.Add(49, m.RetreatTo(lift1, into ? 0.5f : 0.6f), 40.f, 0.8f);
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
  return true;
}

// pour / pour_preheat: tip the source over the receiver's mouth; the contents move across
// while the stream runs. False when either item is not in the scene.
// Long by design: one skill's choreography on the script clock, key frame after key frame.
bool PourMotion(const Motion& m, const SkillCall& call) {
  const ScenePose& p0 = m.p0;
  const ScenePose& p1 = m.p1;
  const float f = m.f;
  ScenePose& p = m.p;
  ArmTrack& track = m.track;
  const auto src_kind = ArgItem(call.args[0]);
  const auto dst_kind = ArgItem(call.args.size() > 1 ? call.args[1] : "");
  ItemPose* src = src_kind ? p.Find(*src_kind) : nullptr;
  ItemPose* dst = dst_kind ? p.Find(*dst_kind) : nullptr;
  const ItemPose* src1 = src_kind ? p1.Find(*src_kind) : nullptr;
  const ItemPose* dst1 = dst_kind ? p1.Find(*dst_kind) : nullptr;
  if (!src || !dst || !src1 || !dst1) return false;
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

  return true;
}

}  // namespace

ScenePose SceneModel::WindowPose(const State& before, std::string_view skill, const State& after, int frame) const {
  const ScenePose p0 = RestPose(before);
  if (frame <= 0) return p0;
  const ScenePose p1 = RestPose(after);
  auto call = ParseSkill(skill);
  if (!call.ok()) return p0;
  ScenePose p = p0;
  ArmTrack track;
  track.keys.push_back(RestKey(layout_, 0));
  track.keys.push_back(RestKey(layout_, 2));
  // The choreography is written on a 0..49 script clock; SkillScriptTime maps the skill's
  // frame (0..kSkillFrames-1) onto it.
  const Motion m{layout_, p0, p1, SkillScriptTime(frame), p, track};
  const std::string& verb = call->verb;
  bool known = true;
  if (verb == "open" || verb == "close") {
    known = DoorMotion(m, *call);
  } else if (verb == "set") {
    KnobMotion(m);
  } else if (verb == "move") {
    known = MoveMotion(m, *call);
  } else if (verb == "pour" || verb == "pour_preheat") {
    known = PourMotion(m, *call);
  }
  if (!known) return p0;
  p.arm = PoseFromTip(layout_, track.At(m.f));
  return p;
}

}  // namespace concepttree::sim
