// Typed symbolic scene state of each task, and the skills as state transitions with
// preconditions and effects.
//
//   State s = State::Initial(TaskId::kHeatBread);
//   ASSIGN_OR_RETURN(s, s.Apply("open(microwave)"));
//   auto bad = s.Apply("set(switch)");     // FailedPrecondition: "the microwave door is open ..."
//   const HeatBreadState& hb = s.heat_bread();
//
// Apply is pure: it returns the next state and leaves `*this` unchanged. A skill outside
// the task's library is InvalidArgument; a skill whose preconditions fail is
// FailedPrecondition with the failing condition in words. The state says what is where;
// what the camera sees of it (doors hide contents, the arm occludes) is decided by the
// scene geometry (scene.h) and the concept rules (concepts.h).
//
// Thread-safety: value type; const methods are safe to call concurrently.
#pragma once

#include <string>
#include <string_view>
#include <variant>

#include "absl/status/statusor.h"
#include "common/sim/task.h"

namespace concepttree::sim {

// Where an object rests. kCounter is the work surface (the Coffee task calls it "table").
enum class Place : uint8_t { kCounter, kFridge, kCabinet, kMicrowave, kPlate, kBin, kInCup, kOnPot, kGripper };
std::string_view PlaceName(Place place);

enum class Liquid : uint8_t { kNone, kWater, kCoffee, kCola };
std::string_view LiquidName(Liquid liquid);
// Dark liquids are coffee and cola; water is clear.
bool IsDark(Liquid liquid);

struct Contents {
  Liquid liquid = Liquid::kNone;
  float level = 0.f;  // fraction of the container's height, 0 = empty
  bool empty() const { return liquid == Liquid::kNone || level <= 0.f; }
  friend bool operator==(const Contents&, const Contents&) = default;
};

struct FruitsSnacksState {
  bool fridge_open = false;
  bool cabinet_open = false;
  Place mango = Place::kCounter;  // round green
  Place lemon = Place::kCounter;  // round yellow
  Place orange = Place::kCounter;
  Place cheezit = Place::kCounter;  // small red box
  Place jello = Place::kCounter;    // small light box
  friend bool operator==(const FruitsSnacksState&, const FruitsSnacksState&) = default;
};

// The microwave's display: a clock when idle, a count-down while heating, "End" when
// heating finished (cleared when the door opens). It is the only cue that tells the
// scene before set(switch) from the scene before the second open(microwave).
enum class MicrowaveDisplay : uint8_t { kClock, kHeating, kEnd };
std::string_view DisplayName(MicrowaveDisplay display);

struct HeatBreadState {
  bool door_open = false;
  Place bread = Place::kCounter;  // kCounter, kMicrowave or kPlate
  bool bread_heated = false;
  MicrowaveDisplay display = MicrowaveDisplay::kClock;
  friend bool operator==(const HeatBreadState&, const HeatBreadState&) = default;
};

struct ColaState {
  bool fridge_open = false;
  Place ice_cup = Place::kFridge;  // kFridge or kCounter
  Place cola = Place::kCounter;    // the can: kCounter or kBin
  Place milk = Place::kCounter;    // kCounter or kFridge
  Place straw = Place::kCounter;   // kCounter or kInCup
  Contents cup;                    // ice only (no liquid) until the cola is poured
  float can_level = 1.f;           // cola left in the can
  friend bool operator==(const ColaState&, const ColaState&) = default;
};

// What sits in the funnel (dripper): nothing, dry coffee powder, bloomed (wetted) grounds,
// spent grounds after the main pour.
enum class FunnelLoad : uint8_t { kEmpty, kPowder, kBloomed, kSpent };
std::string_view FunnelLoadName(FunnelLoad load);

struct CoffeeState {
  Place funnel = Place::kCounter;  // kCounter (on the table) or kOnPot
  FunnelLoad funnel_load = FunnelLoad::kEmpty;
  Contents pot;         // the glass server below the funnel
  Contents cup;         // clear cup that takes the preheat water
  Contents coffee_cup;  // the mug that takes the coffee
  bool powder_in_dish = true;
  float gooseneck_level = 0.6f;  // water in the gooseneck kettle (not a concept)
  float kettle_level = 0.9f;
  friend bool operator==(const CoffeeState&, const CoffeeState&) = default;
};

class State {
 public:
  using Variant = std::variant<FruitsSnacksState, HeatBreadState, ColaState, CoffeeState>;

  // The scene before the first decision of the task (TASKS.md step 1).
  static State Initial(TaskId task);
  explicit State(Variant v) : v_(std::move(v)) {}

  TaskId task() const { return static_cast<TaskId>(v_.index()); }
  const TaskSpec& spec() const { return GetTask(task()); }
  const Variant& variant() const { return v_; }

  // Typed access; aborts when the state belongs to another task (a programming error).
  const FruitsSnacksState& fruits_snacks() const { return std::get<FruitsSnacksState>(v_); }
  const HeatBreadState& heat_bread() const { return std::get<HeatBreadState>(v_); }
  const ColaState& cola() const { return std::get<ColaState>(v_); }
  const CoffeeState& coffee() const { return std::get<CoffeeState>(v_); }

  // The state after `skill` ran successfully (see the header comment for the errors).
  absl::StatusOr<State> Apply(std::string_view skill) const;
  // Ok iff Apply(skill) would succeed.
  absl::Status CheckPreconditions(std::string_view skill) const;

  // The task is solved (the state after the whole expert sequence).
  bool IsGoal() const;
  // One line, e.g. "door=open bread=microwave heated=no display=clock".
  std::string DebugString() const;

  friend bool operator==(const State&, const State&) = default;

 private:
  Variant v_;
};

}  // namespace concepttree::sim
