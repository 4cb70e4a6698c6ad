#include "common/sim/concepts.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace concepttree::sim {
namespace {

// Salience of things that are there but hard to make out.
constexpr float kThroughWindow = 0.65f;  // microwave content behind the tinted glass
constexpr float kInBinMesh = 0.75f;      // the can behind the bin's mesh
constexpr float kThinLayer = 0.35f;      // a few millimetres of liquid in the pot
constexpr float kInFunnel = 0.55f;       // powder / grounds seen over the funnel's rim
constexpr float kSmallLiquid = 0.85f;    // liquid in the small ice cup
constexpr float kTilt = 0.8f;            // a tipped kettle in the gripper

bool IsFruit(ItemKind k) { return k == ItemKind::kMango || k == ItemKind::kLemon || k == ItemKind::kOrange; }
bool IsBox(ItemKind k) { return k == ItemKind::kCheezIt || k == ItemKind::kJellO; }
bool IsElongated(ItemKind k) { return k == ItemKind::kElongatedRed || k == ItemKind::kElongatedYellow; }

class Judge {
 public:
  Judge(const SceneLayout& layout, const ScenePose& pose, const TaskSpec& task)
      : L_(layout), p_(pose), task_(task) {
    out_.value.assign(task.concepts.size(), 0);
    out_.salience.assign(task.concepts.size(), 1.f);
  }

  // 0 when the camera cannot see the item, otherwise how clearly (0, 1].
  float Seen(const ItemPose* it) const {
    if (it == nullptr) return 0.f;
    float s = 1.f;
    switch (it->place) {
      case Place::kFridge:
        if (p_.fridge_door < kDoorShowsInside) return 0.f;
        break;
      case Place::kCabinet:
        if (p_.cabinet_door < kDoorShowsInside) return 0.f;
        break;
      case Place::kMicrowave:
        if (p_.microwave_door < kDoorShowsInside) s = kThroughWindow;
        break;
      case Place::kBin:
        s = kInBinMesh;
        break;
      default:
        break;
    }
    const float occ = ArmOcclusion(L_, p_, *it);
    if (occ > kOccludedFraction) return 0.f;
    return s * (1.f - occ);
  }
  float Seen(ItemKind k) const { return Seen(p_.Find(k)); }
  // Max salience over the visible items matching `pred`, 0 if none.
  template <typename Pred>
  float AnySeen(Pred pred) const {
    float best = 0.f;
    for (const ItemPose& it : p_.items)
      if (pred(it)) best = std::max(best, Seen(&it));
    return best;
  }
  bool At(ItemKind k, Place place) const {
    const ItemPose* it = p_.Find(k);
    return it != nullptr && it->place == place;
  }

  // Sets concept `name` to true with salience `s` when s > 0.
  void Set(const char* name, float s) {
    const int i = task_.ConceptIndex(name);
    if (i < 0) return;  // a rule for a concept this task lacks is a no-op
    out_.value[i] = s > 0.f ? 1 : 0;
    out_.salience[i] = s > 0.f ? std::clamp(s, 0.05f, 1.f) : 1.f;
  }
  void Set(const char* name, bool v, float s) { Set(name, v ? s : 0.f); }

  const ScenePose& pose() const { return p_; }
  ConceptTruth Take() { return std::move(out_); }

 private:
  const SceneLayout& L_;
  const ScenePose& p_;
  const TaskSpec& task_;
  ConceptTruth out_;
};

void FruitsSnacks(Judge& j) {
  const ScenePose& p = j.pose();
  auto on_counter = [&](ItemKind k) { return j.At(k, Place::kCounter) ? j.Seen(k) : 0.f; };
  j.Set("round_orange_object_on_counter", on_counter(ItemKind::kOrange));
  j.Set("round_yellow_object_on_counter", on_counter(ItemKind::kLemon));
  j.Set("round_green_object_on_counter", on_counter(ItemKind::kMango));
  j.Set("elongated_red_object_on_counter", on_counter(ItemKind::kElongatedRed));
  j.Set("elongated_yellow_object_on_counter", on_counter(ItemKind::kElongatedYellow));
  j.Set("small_red_box_on_counter", on_counter(ItemKind::kCheezIt));
  j.Set("small_light_box_on_counter", on_counter(ItemKind::kJellO));
  auto in = [&](Place place, auto pred) {
    return j.AnySeen([&](const ItemPose& it) { return it.place == place && pred(it.kind); });
  };
  j.Set("round_object_inside_fridge", in(Place::kFridge, IsFruit));
  j.Set("elongated_object_inside_fridge", in(Place::kFridge, IsElongated));
  j.Set("round_object_inside_cabinet", in(Place::kCabinet, IsFruit));
  j.Set("elongated_object_inside_cabinet", in(Place::kCabinet, IsElongated));
  j.Set("box_object_inside_cabinet", in(Place::kCabinet, IsBox));
  auto any = [](ItemKind) { return true; };
  j.Set("any_object_on_counter", in(Place::kCounter, any));
  j.Set("any_object_inside_fridge", in(Place::kFridge, any));
  j.Set("any_object_inside_cabinet", in(Place::kCabinet, any));
  j.Set("fridge_door_open", p.fridge_door >= 0.5f, 1.f);
  j.Set("cabinet_door_open", p.cabinet_door >= 0.5f, 1.f);
}

void HeatBread(Judge& j) {
  const ScenePose& p = j.pose();
  const float bread = j.Seen(ItemKind::kBread);
  const float plate = j.Seen(ItemKind::kPlate);
  j.Set("microwave_door_open", p.microwave_door >= 0.5f, 1.f);
  j.Set("bread_visible", bread);
  j.Set("bread_on_surface", j.At(ItemKind::kBread, Place::kCounter), bread);
  j.Set("bread_inside_microwave", j.At(ItemKind::kBread, Place::kMicrowave), bread);
  const float on_plate = j.At(ItemKind::kBread, Place::kPlate) ? std::min(bread, std::max(plate, 0.5f)) : 0.f;
  j.Set("bread_on_plate", on_plate);
  j.Set("plate_visible", plate);
  j.Set("plate_on_surface", j.At(ItemKind::kPlate, Place::kCounter), plate);
  j.Set("plate_contains_object", on_plate);
  j.Set("object_inside_microwave", j.AnySeen([](const ItemPose& it) { return it.place == Place::kMicrowave; }));
  j.Set("object_on_plate", j.AnySeen([](const ItemPose& it) { return it.place == Place::kPlate; }));
  j.Set("object_on_counter", j.AnySeen([](const ItemPose& it) { return it.place == Place::kCounter; }));
}

void Cola(Judge& j) {
  const ScenePose& p = j.pose();
  const float cup = j.Seen(ItemKind::kIceCup);
  const float can = j.Seen(ItemKind::kColaCan);
  const float milk = j.Seen(ItemKind::kMilk);
  j.Set("fridge_open", p.fridge_door >= 0.5f, 1.f);
  j.Set("cup_visible", cup);
  j.Set("cup_on_surface", j.At(ItemKind::kIceCup, Place::kCounter), cup);
  j.Set("cup_inside_fridge", j.At(ItemKind::kIceCup, Place::kFridge), cup);
  const ItemPose* cup_item = p.Find(ItemKind::kIceCup);
  const bool liquid = cup_item != nullptr && cup_item->contents.liquid != Liquid::kNone && cup_item->contents.level > 0.08f;
  j.Set("cup_contains_liquid", liquid, cup * kSmallLiquid);
  j.Set("can_visible", can);
  j.Set("can_on_surface", j.At(ItemKind::kColaCan, Place::kCounter), can);
  j.Set("bin_visible", j.Seen(ItemKind::kBin));
  j.Set("object_inside_bin", j.AnySeen([](const ItemPose& it) { return it.place == Place::kBin; }));
  j.Set("milk_bottle_visible", milk);
  j.Set("milk_bottle_on_surface", j.At(ItemKind::kMilk, Place::kCounter), milk);
  j.Set("milk_bottle_inside_fridge", j.At(ItemKind::kMilk, Place::kFridge), milk);
  j.Set("object_inside_fridge", j.AnySeen([](const ItemPose& it) { return it.place == Place::kFridge; }));
  j.Set("object_on_surface", j.AnySeen([](const ItemPose& it) { return it.place == Place::kCounter; }));
}

void Coffee(Judge& j) {
  const ScenePose& p = j.pose();
  const ItemPose* funnel = p.Find(ItemKind::kFunnel);
  const ItemPose* pot = p.Find(ItemKind::kPot);
  const ItemPose* cup = p.Find(ItemKind::kCup);
  const ItemPose* mug = p.Find(ItemKind::kCoffeeCup);
  const ItemPose* gn = p.Find(ItemKind::kGooseneck);
  const ItemPose* dish = p.Find(ItemKind::kPowderDish);
  const float sf = j.Seen(funnel), sp = j.Seen(pot), sc = j.Seen(cup), sm = j.Seen(mug), sg = j.Seen(gn);
  j.Set("funnel_visible", sf);
  j.Set("pot_visible", sp);
  j.Set("kettle_visible", j.Seen(ItemKind::kKettle));
  j.Set("gooseneck_kettle_visible", sg);
  j.Set("cup_visible", sc);
  j.Set("coffee_cup_visible", sm);

  const auto load = funnel ? static_cast<FunnelLoad>(static_cast<int>(std::lround(funnel->load))) : FunnelLoad::kEmpty;
  float powder = 0.f;
  if (dish != nullptr && dish->load > 0.05f) powder = std::max(powder, j.Seen(dish));
  if (load != FunnelLoad::kEmpty) powder = std::max(powder, sf * kInFunnel);
  if (p.stream.on && p.stream.powder) powder = std::max(powder, 0.7f);
  j.Set("coffee_powder_visible", powder);

  bool above_pot = false;
  if (funnel != nullptr && pot != nullptr) {
    const cv::Rect2f pb = ItemBounds(*pot), fb = ItemBounds(*funnel);
    const float fx = fb.x + fb.width / 2;
    above_pot = fx > pb.x && fx < pb.x + pb.width && fb.y + fb.height <= pb.y + 14.f;
  }
  j.Set("funnel_above_pot", above_pot, sf);
  j.Set("funnel_above_table_surface", !above_pot, sf);

  auto has_liquid = [](const ItemPose* it) { return it != nullptr && !it->contents.empty() && it->contents.level > 0.01f; };
  auto dark = [&](const ItemPose* it) { return has_liquid(it) && IsDark(it->contents.liquid); };
  j.Set("cup_empty", !has_liquid(cup), sc);
  j.Set("cup_contains_liquid", has_liquid(cup), sc);
  j.Set("cup_contains_dark_liquid", dark(cup), sc);
  j.Set("coffee_cup_empty", !has_liquid(mug), sm);
  j.Set("coffee_cup_contains_liquid", has_liquid(mug), sm);
  j.Set("coffee_cup_contains_dark_liquid", dark(mug), sm);
  j.Set("funnel_empty", load == FunnelLoad::kEmpty, sf);
  const float pot_level = pot ? pot->contents.level : 0.f;
  j.Set("pot_contains_liquid", has_liquid(pot), sp * (pot_level < 0.1f ? kThinLayer : 1.f));
  j.Set("pot_empty", !has_liquid(pot), sp);
  const float tilt = gn ? std::abs(gn->tilt_deg) : 0.f;
  j.Set("gooseneck_kettle_upright", tilt < 10.f, sg);
  j.Set("gooseneck_kettle_tilted", tilt >= 20.f, sg * kTilt);
  const bool pouring = p.stream.on && p.stream.source == ItemKind::kGooseneck && p.stream.target == ItemKind::kFunnel;
  j.Set("gooseneck_kettle_pouring_to_funnel", pouring, sg * kTilt);
}

}  // namespace

ConceptTruth EvaluateConcepts(const SceneLayout& layout, const ScenePose& pose) {
  const TaskSpec& task = GetTask(pose.task);
  Judge j(layout, pose, task);
  switch (pose.task) {
    case TaskId::kFruitsSnacks: FruitsSnacks(j); break;
    case TaskId::kHeatBread: HeatBread(j); break;
    case TaskId::kCola: Cola(j); break;
    case TaskId::kCoffee: Coffee(j); break;
  }
  return j.Take();
}

}  // namespace concepttree::sim
