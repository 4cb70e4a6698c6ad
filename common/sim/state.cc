#include "common/sim/state.h"

#include <algorithm>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"

namespace concepttree::sim {
namespace {

absl::Status Refuse(std::string_view skill, std::string_view why) {
  return absl::FailedPreconditionError(absl::StrCat("cannot run ", std::string(skill), ": ", std::string(why)));
}

std::string Where(Place p) { return std::string(PlaceName(p)); }

// ---------------------------------------------------------------- Fruits-Snacks
absl::StatusOr<FruitsSnacksState> ApplyFruitsSnacks(FruitsSnacksState s, std::string_view skill) {
  if (skill == "open(fridge)") {
    if (s.fridge_open) return Refuse(skill, "the fridge is already open");
    s.fridge_open = true;
  } else if (skill == "close(fridge)") {
    if (!s.fridge_open) return Refuse(skill, "the fridge is already closed");
    s.fridge_open = false;
  } else if (skill == "open(cabinet)") {
    if (s.cabinet_open) return Refuse(skill, "the cabinet is already open");
    s.cabinet_open = true;
  } else if (skill == "close(cabinet)") {
    if (!s.cabinet_open) return Refuse(skill, "the cabinet is already closed");
    s.cabinet_open = false;
  } else {
    Place* item = nullptr;
    std::string name;
    Place dest = Place::kFridge;
    if (skill == "move(mango, fridge)") item = &s.mango, name = "the mango";
    if (skill == "move(lemon, fridge)") item = &s.lemon, name = "the lemon";
    if (skill == "move(orange, fridge)") item = &s.orange, name = "the orange";
    if (skill == "move(cheezit, cabinet)") item = &s.cheezit, name = "the Cheez-It box", dest = Place::kCabinet;
    if (skill == "move(jello, cabinet)") item = &s.jello, name = "the Jell-O box", dest = Place::kCabinet;
    if (item == nullptr) return absl::InternalError(absl::StrCat("unhandled skill ", std::string(skill)));
    if (*item != Place::kCounter) return Refuse(skill, absl::StrCat(name, " is not on the counter (it is in the ", Where(*item), ")"));
    const bool open = dest == Place::kFridge ? s.fridge_open : s.cabinet_open;
    if (!open) return Refuse(skill, absl::StrCat("the ", Where(dest), " is closed; open(", Where(dest), ") first"));
    *item = dest;
  }
  return s;
}

bool GoalFruitsSnacks(const FruitsSnacksState& s) {
  return !s.fridge_open && !s.cabinet_open && s.mango == Place::kFridge && s.lemon == Place::kFridge &&
         s.orange == Place::kFridge && s.cheezit == Place::kCabinet && s.jello == Place::kCabinet;
}

// ---------------------------------------------------------------- Heat-Bread
absl::StatusOr<HeatBreadState> ApplyHeatBread(HeatBreadState s, std::string_view skill) {
  if (skill == "open(microwave)") {
    if (s.door_open) return Refuse(skill, "the microwave door is already open");
    s.door_open = true;
    // Opening the door clears "End" back to the clock, like a household microwave.
    s.display = MicrowaveDisplay::kClock;
  } else if (skill == "close(microwave)") {
    if (!s.door_open) return Refuse(skill, "the microwave door is already closed");
    s.door_open = false;
  } else if (skill == "set(switch)") {
    if (s.door_open) return Refuse(skill, "the microwave door is open; it only heats with the door closed");
    // The timer is short: heating has finished by the next decision frame.
    s.display = MicrowaveDisplay::kEnd;
    if (s.bread == Place::kMicrowave) s.bread_heated = true;
  } else if (skill == "move(bread, microwave)") {
    if (s.bread == Place::kMicrowave) return Refuse(skill, "the bread is already inside the microwave");
    if (!s.door_open) return Refuse(skill, "the microwave door is closed; open(microwave) first");
    s.bread = Place::kMicrowave;
  } else if (skill == "move(bread, plate)") {
    if (s.bread == Place::kPlate) return Refuse(skill, "the bread is already on the plate");
    if (s.bread == Place::kMicrowave && !s.door_open)
      return Refuse(skill, "the bread is inside the closed microwave; open(microwave) first");
    s.bread = Place::kPlate;
  } else {
    return absl::InternalError(absl::StrCat("unhandled skill ", std::string(skill)));
  }
  return s;
}

bool GoalHeatBread(const HeatBreadState& s) { return !s.door_open && s.bread == Place::kPlate && s.bread_heated; }

// ---------------------------------------------------------------- Cola
absl::StatusOr<ColaState> ApplyCola(ColaState s, std::string_view skill) {
  if (skill == "open(fridge)") {
    if (s.fridge_open) return Refuse(skill, "the fridge is already open");
    s.fridge_open = true;
  } else if (skill == "close(fridge)") {
    if (!s.fridge_open) return Refuse(skill, "the fridge is already closed");
    s.fridge_open = false;
  } else if (skill == "move(ice_cup, table)") {
    if (s.ice_cup != Place::kFridge) return Refuse(skill, "the ice cup is not in the fridge (it is already on the table)");
    if (!s.fridge_open) return Refuse(skill, "the ice cup is inside the closed fridge; open(fridge) first");
    s.ice_cup = Place::kCounter;
  } else if (skill == "move(milk, fridge)") {
    if (s.milk != Place::kCounter) return Refuse(skill, "the milk bottle is not on the counter");
    if (!s.fridge_open) return Refuse(skill, "the fridge is closed; open(fridge) first");
    s.milk = Place::kFridge;
  } else if (skill == "move(cola, bin)") {
    if (s.cola != Place::kCounter) return Refuse(skill, "the cola can is not on the counter (it is in the bin)");
    s.cola = Place::kBin;
  } else if (skill == "move(straw, ice_cup)") {
    if (s.straw != Place::kCounter) return Refuse(skill, "the straw is already in the cup");
    if (s.ice_cup != Place::kCounter) return Refuse(skill, "the ice cup is not on the table; move(ice_cup, table) first");
    s.straw = Place::kInCup;
  } else if (skill == "pour(cola, ice_cup)") {
    if (s.cola != Place::kCounter) return Refuse(skill, "the cola can is in the bin");
    if (s.can_level <= 0.f) return Refuse(skill, "the cola can is empty");
    if (s.ice_cup != Place::kCounter) return Refuse(skill, "the ice cup is not on the table; move(ice_cup, table) first");
    if (!s.cup.empty()) return Refuse(skill, "the ice cup already holds cola");
    s.cup = {Liquid::kCola, 0.7f};
    s.can_level = 0.f;
  } else {
    return absl::InternalError(absl::StrCat("unhandled skill ", std::string(skill)));
  }
  return s;
}

bool GoalCola(const ColaState& s) {
  return !s.fridge_open && s.ice_cup == Place::kCounter && s.cup.liquid == Liquid::kCola && s.straw == Place::kInCup &&
         s.cola == Place::kBin && s.milk == Place::kFridge;
}

// ---------------------------------------------------------------- Coffee
constexpr float kPourUse = 0.3f;      // gooseneck water used by a preheat or main pour
constexpr float kBloomUse = 0.15f;    // ... by the bloom (preheat pour over powder)
constexpr float kMinGooseneck = 0.12f;

absl::StatusOr<CoffeeState> ApplyCoffee(CoffeeState s, std::string_view skill) {
  if (skill == "move(funnel, pot)") {
    if (s.funnel == Place::kOnPot) return Refuse(skill, "the funnel already sits on the pot");
    s.funnel = Place::kOnPot;
  } else if (skill == "move(funnel, table)") {
    if (s.funnel == Place::kCounter) return Refuse(skill, "the funnel is already on the table");
    s.funnel = Place::kCounter;
  } else if (skill == "pour_preheat(gooseneck_kettle, funnel)" || skill == "pour(gooseneck_kettle, funnel)") {
    const bool preheat = skill == "pour_preheat(gooseneck_kettle, funnel)";
    if (s.funnel != Place::kOnPot) return Refuse(skill, "the funnel is not on the pot; move(funnel, pot) first");
    const bool grounds = s.funnel_load == FunnelLoad::kPowder || s.funnel_load == FunnelLoad::kBloomed;
    const float use = preheat && grounds ? kBloomUse : kPourUse;
    if (s.gooseneck_level < use + kMinGooseneck - 1e-4f)
      return Refuse(skill, absl::StrFormat("the gooseneck kettle holds too little water (%.2f); "
                                           "pour(kettle, gooseneck_kettle) first",
                                           s.gooseneck_level));
    s.gooseneck_level -= use;
    if (preheat && s.funnel_load == FunnelLoad::kPowder) {
      // Bloom: the grounds soak up most of the water; a thin dark layer drips into the pot.
      s.funnel_load = FunnelLoad::kBloomed;
      if (s.pot.empty()) s.pot = {Liquid::kCoffee, 0.f};
      s.pot.liquid = Liquid::kCoffee;
      s.pot.level = std::min(1.f, s.pot.level + 0.05f);
    } else if (grounds) {
      s.funnel_load = FunnelLoad::kSpent;
      s.pot.liquid = Liquid::kCoffee;
      s.pot.level = std::min(1.f, s.pot.level + 0.45f);
    } else {
      // Water through the empty (or spent) funnel: preheats the funnel and the pot.
      if (s.pot.empty()) s.pot = {Liquid::kWater, 0.f};
      s.pot.level = std::min(1.f, s.pot.level + 0.4f);
    }
  } else if (skill == "pour(pot, cup)" || skill == "pour(pot, coffee_cup)") {
    Contents& dest = skill == "pour(pot, cup)" ? s.cup : s.coffee_cup;
    const std::string dest_name = skill == "pour(pot, cup)" ? "the cup" : "the coffee cup";
    if (s.funnel == Place::kOnPot) return Refuse(skill, "the funnel sits on the pot; move(funnel, table) first");
    if (s.pot.empty()) return Refuse(skill, "the pot is empty");
    if (!dest.empty()) return Refuse(skill, absl::StrCat(dest_name, " is not empty"));
    dest = {s.pot.liquid, std::min(0.85f, s.pot.level * 1.6f)};
    s.pot = {};
  } else if (skill == "pour(coffee_powder, funnel)") {
    if (!s.powder_in_dish) return Refuse(skill, "the coffee powder has already been poured");
    if (s.funnel_load != FunnelLoad::kEmpty) return Refuse(skill, "the funnel is not empty");
    s.powder_in_dish = false;
    s.funnel_load = FunnelLoad::kPowder;
  } else if (skill == "pour(kettle, gooseneck_kettle)") {
    if (s.kettle_level < 0.1f) return Refuse(skill, "the kettle is empty");
    if (s.gooseneck_level > 0.95f) return Refuse(skill, "the gooseneck kettle is already full");
    const float add = std::min(s.kettle_level, 1.f - s.gooseneck_level);
    s.kettle_level -= add;
    s.gooseneck_level += add;
  } else {
    return absl::InternalError(absl::StrCat("unhandled skill ", std::string(skill)));
  }
  return s;
}

bool GoalCoffee(const CoffeeState& s) {
  return s.funnel == Place::kCounter && s.cup.liquid == Liquid::kWater && s.coffee_cup.liquid == Liquid::kCoffee &&
         !s.coffee_cup.empty() && s.funnel_load == FunnelLoad::kSpent;
}

const char* YesNo(bool b) { return b ? "yes" : "no"; }

}  // namespace

std::string_view PlaceName(Place place) {
  switch (place) {
    case Place::kCounter: return "counter";
    case Place::kFridge: return "fridge";
    case Place::kCabinet: return "cabinet";
    case Place::kMicrowave: return "microwave";
    case Place::kPlate: return "plate";
    case Place::kBin: return "bin";
    case Place::kInCup: return "cup";
    case Place::kOnPot: return "pot";
    case Place::kGripper: return "gripper";
  }
  return "?";
}

std::string_view LiquidName(Liquid liquid) {
  switch (liquid) {
    case Liquid::kNone: return "none";
    case Liquid::kWater: return "water";
    case Liquid::kCoffee: return "coffee";
    case Liquid::kCola: return "cola";
  }
  return "?";
}

bool IsDark(Liquid liquid) { return liquid == Liquid::kCoffee || liquid == Liquid::kCola; }

std::string_view DisplayName(MicrowaveDisplay display) {
  switch (display) {
    case MicrowaveDisplay::kClock: return "clock";
    case MicrowaveDisplay::kHeating: return "heating";
    case MicrowaveDisplay::kEnd: return "end";
  }
  return "?";
}

std::string_view FunnelLoadName(FunnelLoad load) {
  switch (load) {
    case FunnelLoad::kEmpty: return "empty";
    case FunnelLoad::kPowder: return "powder";
    case FunnelLoad::kBloomed: return "bloomed";
    case FunnelLoad::kSpent: return "spent";
  }
  return "?";
}

State State::Initial(TaskId task) {
  switch (task) {
    case TaskId::kFruitsSnacks: return State(FruitsSnacksState{});
    case TaskId::kHeatBread: return State(HeatBreadState{});
    case TaskId::kCola: return State(ColaState{});
    case TaskId::kCoffee: return State(CoffeeState{});
  }
  return State(FruitsSnacksState{});
}

absl::StatusOr<State> State::Apply(std::string_view skill) const {
  RETURN_IF_ERROR(CheckSkillInLibrary(spec(), skill));
  return std::visit(
      [&](const auto& s) -> absl::StatusOr<State> {
        using T = std::decay_t<decltype(s)>;
        absl::StatusOr<T> next;
        if constexpr (std::is_same_v<T, FruitsSnacksState>) next = ApplyFruitsSnacks(s, skill);
        if constexpr (std::is_same_v<T, HeatBreadState>) next = ApplyHeatBread(s, skill);
        if constexpr (std::is_same_v<T, ColaState>) next = ApplyCola(s, skill);
        if constexpr (std::is_same_v<T, CoffeeState>) next = ApplyCoffee(s, skill);
        if (!next.ok()) return next.status();
        return State(*std::move(next));
      },
      v_);
}

absl::Status State::CheckPreconditions(std::string_view skill) const { return Apply(skill).status(); }

bool State::IsGoal() const {
  return std::visit(
      [](const auto& s) {
        using T = std::decay_t<decltype(s)>;
        if constexpr (std::is_same_v<T, FruitsSnacksState>) return GoalFruitsSnacks(s);
        if constexpr (std::is_same_v<T, HeatBreadState>) return GoalHeatBread(s);
        if constexpr (std::is_same_v<T, ColaState>) return GoalCola(s);
        if constexpr (std::is_same_v<T, CoffeeState>) return GoalCoffee(s);
      },
      v_);
}

std::string State::DebugString() const {
  return std::visit(
      [](const auto& s) -> std::string {
        using T = std::decay_t<decltype(s)>;
        if constexpr (std::is_same_v<T, FruitsSnacksState>) {
          return absl::StrCat("fridge=", s.fridge_open ? "open" : "closed", " cabinet=", s.cabinet_open ? "open" : "closed",
                              " mango=", Where(s.mango), " lemon=", Where(s.lemon), " orange=", Where(s.orange),
                              " cheezit=", Where(s.cheezit), " jello=", Where(s.jello));
        }
        if constexpr (std::is_same_v<T, HeatBreadState>) {
          return absl::StrCat("door=", s.door_open ? "open" : "closed", " bread=", Where(s.bread),
                              " heated=", YesNo(s.bread_heated), " display=", std::string(DisplayName(s.display)));
        }
        if constexpr (std::is_same_v<T, ColaState>) {
          return absl::StrCat("fridge=", s.fridge_open ? "open" : "closed", " ice_cup=", Where(s.ice_cup),
                              " cup=", std::string(LiquidName(s.cup.liquid)), " can=", Where(s.cola),
                              absl::StrFormat(" can_level=%.2f", s.can_level), " milk=", Where(s.milk),
                              " straw=", Where(s.straw));
        }
        if constexpr (std::is_same_v<T, CoffeeState>) {
          return absl::StrCat("funnel=", Where(s.funnel), " load=", std::string(FunnelLoadName(s.funnel_load)),
                              absl::StrFormat(" pot=%s:%.2f cup=%s:%.2f coffee_cup=%s:%.2f",
                                              std::string(LiquidName(s.pot.liquid)), s.pot.level,
                                              std::string(LiquidName(s.cup.liquid)), s.cup.level,
                                              std::string(LiquidName(s.coffee_cup.liquid)), s.coffee_cup.level),
                              " powder_in_dish=", YesNo(s.powder_in_dish),
                              absl::StrFormat(" gooseneck=%.2f kettle=%.2f", s.gooseneck_level, s.kettle_level));
        }
      },
      v_);
}

}  // namespace concepttree::sim
