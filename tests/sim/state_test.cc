// Tasks, symbolic state transitions and concept ground truth of the simulated kitchen.
#include <string>
#include <vector>

#include "common/sim/concepts.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::sim {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// The states before each decision of the expert sequence (size steps + 1).
std::vector<State> ExpertStates(const TaskSpec& t) {
  std::vector<State> states{State::Initial(t.task_id)};
  for (const std::string& skill : t.expert_sequence) {
    auto next = states.back().Apply(skill);
    EXPECT_TRUE(next.ok()) << t.id << " " << skill << ": " << next.status();
    if (!next.ok()) break;
    states.push_back(*next);
  }
  return states;
}

// Ground truth at the decision frame before each step (1-based steps as in TASKS.md).
std::vector<ConceptTruth> DecisionTruth(const TaskSpec& t, const Variation& v) {
  const SceneModel model(t.task_id, v);
  std::vector<ConceptTruth> out;
  for (const State& s : ExpertStates(t)) out.push_back(EvaluateConcepts(model.layout(), model.RestPose(s)));
  return out;
}

uint8_t Value(const TaskSpec& t, const ConceptTruth& truth, const std::string& name) {
  const int k = t.ConceptIndex(name);
  EXPECT_GE(k, 0) << name;
  return k < 0 ? 0 : truth.value[k];
}

TEST(TaskTest, FourTasksAsInThePaper) {
  const auto& tasks = AllTasks();
  ASSERT_EQ(tasks.size(), 4u);
  EXPECT_EQ(tasks[0].id, "fruits-snacks");
  EXPECT_EQ(tasks[1].id, "heat-bread");
  EXPECT_EQ(tasks[2].id, "cola");
  EXPECT_EQ(tasks[3].id, "coffee");
  const int skills[] = {9, 5, 7, 8}, steps[] = {9, 7, 9, 11}, concepts[] = {17, 11, 14, 21};
  const int frames[] = {2250, 1750, 2250, 2750}, eval[] = {10, 10, 10, 5};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(static_cast<int>(tasks[i].skills.size()), skills[i]) << tasks[i].id;
    EXPECT_EQ(tasks[i].num_steps(), steps[i]) << tasks[i].id;
    EXPECT_EQ(tasks[i].num_concepts(), concepts[i]) << tasks[i].id;
    EXPECT_EQ(tasks[i].training_frames, frames[i]) << tasks[i].id;
    EXPECT_EQ(tasks[i].eval_episodes, eval[i]) << tasks[i].id;
    EXPECT_DOUBLE_EQ(tasks[i].skill_loss_weight, i == 3 ? 0.5 : 0.1);
    for (const auto& s : tasks[i].expert_sequence) EXPECT_GE(tasks[i].SkillIndex(s), 0) << s;
  }
  EXPECT_EQ(tasks[0].concepts.front(), "round_orange_object_on_counter");
  EXPECT_EQ(tasks[0].concepts.back(), "cabinet_door_open");
  EXPECT_EQ(tasks[1].concepts.front(), "microwave_door_open");
  EXPECT_EQ(tasks[2].concepts[4], "cup_contains_liquid");
  EXPECT_EQ(tasks[3].concepts.back(), "gooseneck_kettle_pouring_to_funnel");
  EXPECT_EQ(tasks[3].expert_sequence[1], "pour_preheat(gooseneck_kettle, funnel)");
}

TEST(TaskTest, LookupIsForgivingAboutSpellingButNotNames) {
  EXPECT_EQ((*FindTask("Heat-Bread"))->id, "heat-bread");
  EXPECT_EQ((*FindTask("fruits_snacks"))->id, "fruits-snacks");
  EXPECT_EQ(GetTask("COFFEE").task_id, TaskId::kCoffee);
  auto bad = FindTask("tea");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(bad.status().message(), HasSubstr("fruits-snacks, heat-bread, cola, coffee"));
}

TEST(TaskTest, ParseSkill) {
  auto c = ParseSkill("move(mango, fridge)");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->verb, "move");
  EXPECT_THAT(c->args, ElementsAre("mango", "fridge"));
  EXPECT_THAT((*ParseSkill("set(switch)")).args, ElementsAre("switch"));
  EXPECT_FALSE(ParseSkill("open fridge").ok());
  EXPECT_FALSE(ParseSkill("move(a,)").ok());
  EXPECT_FALSE(ParseSkill("move(a, b, c)").ok());
}

TEST(StateTest, EveryExpertSequenceReachesTheGoal) {
  for (const TaskSpec& t : AllTasks()) {
    const std::vector<State> states = ExpertStates(t);
    ASSERT_EQ(static_cast<int>(states.size()), t.num_steps() + 1) << t.id;
    for (int k = 0; k < t.num_steps(); ++k) EXPECT_FALSE(states[k].IsGoal()) << t.id << " before step " << k + 1;
    EXPECT_TRUE(states.back().IsGoal()) << t.id << ": " << states.back().DebugString();
  }
}

TEST(StateTest, FailedPreconditionsAreRefusedWithAReason) {
  const State fs = State::Initial(TaskId::kFruitsSnacks);
  auto r = fs.Apply("move(mango, fridge)");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(r.status().message(), HasSubstr("the fridge is closed; open(fridge) first"));
  EXPECT_EQ(fs, State::Initial(TaskId::kFruitsSnacks));  // Apply is pure
  EXPECT_THAT(fs.Apply("close(fridge)").status().message(), HasSubstr("already closed"));

  State hb = *State::Initial(TaskId::kHeatBread).Apply("open(microwave)");
  EXPECT_THAT(hb.Apply("set(switch)").status().message(), HasSubstr("door is open"));
  EXPECT_THAT(State::Initial(TaskId::kHeatBread).Apply("move(bread, microwave)").status().message(),
              HasSubstr("closed"));

  State cf = *State::Initial(TaskId::kCoffee).Apply("move(funnel, pot)");
  EXPECT_THAT(cf.Apply("pour(pot, cup)").status().message(), HasSubstr("funnel sits on the pot"));
  EXPECT_THAT(State::Initial(TaskId::kCoffee).Apply("pour(pot, cup)").status().message(), HasSubstr("pot is empty"));

  State cola = State::Initial(TaskId::kCola);
  EXPECT_THAT(cola.Apply("move(ice_cup, table)").status().message(), HasSubstr("inside the closed fridge"));

  // Not in the library: InvalidArgument, listing the library.
  auto lib = fs.Apply("pour(pot, cup)");
  EXPECT_EQ(lib.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(lib.status().message(), HasSubstr("open(fridge); close(fridge)"));
}

TEST(StateTest, HeatBreadDisplayIsTheOnlyDifferenceBetweenSteps4And5) {
  const std::vector<State> s = ExpertStates(GetTask("heat-bread"));
  const HeatBreadState& s4 = s[3].heat_bread();
  const HeatBreadState& s5 = s[4].heat_bread();
  EXPECT_EQ(s4.door_open, s5.door_open);
  EXPECT_EQ(s4.bread, s5.bread);
  EXPECT_EQ(s4.display, MicrowaveDisplay::kClock);
  EXPECT_EQ(s5.display, MicrowaveDisplay::kEnd);
}

class TruthTest : public ::testing::TestWithParam<int> {
 protected:
  // Param: seed; even seeds train, odd seeds test, plus the neutral variation for seed 0.
  Variation V(TaskId t) const {
    const int seed = GetParam();
    if (seed == 0) return NeutralVariation(t);
    return SampleVariation(t, seed % 2 ? Split::kTest : Split::kTrain, static_cast<uint64_t>(seed));
  }
};

TEST_P(TruthTest, FruitsSnacks) {
  const TaskSpec& t = GetTask("fruits-snacks");
  const auto truth = DecisionTruth(t, V(t.task_id));
  // Step 1: everything on the counter, both doors closed.
  for (const char* c : {"round_orange_object_on_counter", "round_yellow_object_on_counter", "round_green_object_on_counter",
                        "elongated_red_object_on_counter", "elongated_yellow_object_on_counter", "small_red_box_on_counter",
                        "small_light_box_on_counter", "any_object_on_counter"})
    EXPECT_EQ(Value(t, truth[0], c), 1) << c;
  EXPECT_EQ(Value(t, truth[0], "fridge_door_open"), 0);
  EXPECT_EQ(Value(t, truth[0], "round_object_inside_fridge"), 0);
  // Step 2: fridge open, empty.
  EXPECT_EQ(Value(t, truth[1], "fridge_door_open"), 1);
  EXPECT_EQ(Value(t, truth[1], "any_object_inside_fridge"), 0);
  // Step 5: three fruits inside the open fridge, none on the counter.
  EXPECT_EQ(Value(t, truth[4], "round_object_inside_fridge"), 1);
  EXPECT_EQ(Value(t, truth[4], "round_orange_object_on_counter"), 0);
  EXPECT_EQ(Value(t, truth[4], "round_green_object_on_counter"), 0);
  // Step 6: the fruits are in the closed fridge: not visible, so not "inside" either.
  EXPECT_EQ(Value(t, truth[5], "round_object_inside_fridge"), 0);
  EXPECT_EQ(Value(t, truth[5], "any_object_inside_fridge"), 0);
  // Step 9: both boxes inside the open cabinet.
  EXPECT_EQ(Value(t, truth[8], "box_object_inside_cabinet"), 1);
  EXPECT_EQ(Value(t, truth[8], "small_red_box_on_counter"), 0);
  // After the last skill: everything put away behind closed doors.
  EXPECT_EQ(Value(t, truth[9], "any_object_inside_cabinet"), 0);
  // Mostly decided by the current frame: every decision frame is distinct.
  for (int a = 0; a < t.num_steps(); ++a)
    for (int b = a + 1; b < t.num_steps(); ++b) EXPECT_NE(truth[a].value, truth[b].value) << a + 1 << " vs " << b + 1;
}

TEST_P(TruthTest, HeatBreadIsAliasedWithoutHistory) {
  const TaskSpec& t = GetTask("heat-bread");
  const auto truth = DecisionTruth(t, V(t.task_id));
  EXPECT_EQ(truth[2].value, truth[5].value);  // steps 3 and 6
  EXPECT_EQ(truth[3].value, truth[4].value);  // steps 4 and 5 (only the display differs)
  EXPECT_NE(truth[2].value, truth[3].value);
  EXPECT_EQ(Value(t, truth[3], "bread_inside_microwave"), 1);  // through the window
  EXPECT_LT(truth[3].salience[t.ConceptIndex("bread_inside_microwave")], 1.f);
  EXPECT_EQ(Value(t, truth[3], "microwave_door_open"), 0);
  EXPECT_EQ(Value(t, truth[0], "bread_on_surface"), 1);
  EXPECT_EQ(Value(t, truth[6], "bread_on_plate"), 1);
  EXPECT_EQ(Value(t, truth[6], "plate_contains_object"), 1);
}

TEST_P(TruthTest, ColaHidesTheCupInTheClosedFridge) {
  const TaskSpec& t = GetTask("cola");
  const auto truth = DecisionTruth(t, V(t.task_id));
  EXPECT_EQ(Value(t, truth[0], "cup_visible"), 0);
  EXPECT_EQ(Value(t, truth[0], "cup_inside_fridge"), 0);
  EXPECT_EQ(Value(t, truth[1], "cup_inside_fridge"), 1);
  EXPECT_EQ(Value(t, truth[2], "cup_on_surface"), 1);
  EXPECT_EQ(Value(t, truth[3], "cup_contains_liquid"), 0);  // ice only
  EXPECT_EQ(Value(t, truth[4], "cup_contains_liquid"), 1);
  EXPECT_EQ(truth[4].value, truth[5].value);  // the straw is not a concept
  EXPECT_EQ(Value(t, truth[6], "object_inside_bin"), 1);
  EXPECT_EQ(Value(t, truth[6], "can_visible"), 1);
  EXPECT_EQ(Value(t, truth[8], "milk_bottle_inside_fridge"), 1);
}

TEST_P(TruthTest, CoffeeHasSubtleCues) {
  const TaskSpec& t = GetTask("coffee");
  const auto truth = DecisionTruth(t, V(t.task_id));
  EXPECT_EQ(truth[6].value, truth[7].value);  // steps 7 and 8: the refill is not a concept
  EXPECT_EQ(Value(t, truth[0], "funnel_above_table_surface"), 1);
  EXPECT_EQ(Value(t, truth[1], "funnel_above_pot"), 1);
  EXPECT_EQ(Value(t, truth[2], "pot_contains_liquid"), 1);
  EXPECT_EQ(Value(t, truth[4], "cup_contains_liquid"), 1);
  EXPECT_EQ(Value(t, truth[4], "cup_contains_dark_liquid"), 0);  // preheat water is clear
  EXPECT_EQ(Value(t, truth[6], "funnel_empty"), 0);
  // Step 9: the bloom left a thin dark layer: there, but hard to see.
  EXPECT_EQ(Value(t, truth[8], "pot_contains_liquid"), 1);
  EXPECT_LT(truth[8].salience[t.ConceptIndex("pot_contains_liquid")], 0.5f);
  EXPECT_EQ(Value(t, truth[11], "coffee_cup_contains_dark_liquid"), 1);
  // Tilted / pouring never at a decision frame.
  for (const auto& tr : truth) {
    EXPECT_EQ(Value(t, tr, "gooseneck_kettle_tilted"), 0);
    EXPECT_EQ(Value(t, tr, "gooseneck_kettle_pouring_to_funnel"), 0);
    EXPECT_EQ(Value(t, tr, "gooseneck_kettle_upright"), 1);
  }
}

INSTANTIATE_TEST_SUITE_P(Variations, TruthTest, ::testing::Values(0, 1, 2, 3, 4, 7));

TEST(WindowTest, FrameZeroIsTheDecisionFrameAndTheEffectFallsAfterTheWindow) {
  for (const TaskSpec& t : AllTasks()) {
    const SceneModel model(t.task_id, SampleVariation(t.task_id, Split::kTrain, 5));
    const std::vector<State> states = ExpertStates(t);
    for (int k = 0; k < t.num_steps(); ++k) {
      const std::string& skill = t.expert_sequence[k];
      const ScenePose rest = model.RestPose(states[k]);
      const ScenePose f0 = model.WindowPose(states[k], skill, states[k + 1], 0);
      EXPECT_EQ(EvaluateConcepts(model.layout(), f0), EvaluateConcepts(model.layout(), rest));
      EXPECT_EQ(f0.arm.wrist, rest.arm.wrist);
      const ConceptTruth before = EvaluateConcepts(model.layout(), rest);
      const ConceptTruth after = EvaluateConcepts(model.layout(), model.RestPose(states[k + 1]));
      // The window's last frame still shows the state before the skill in every concept the
      // skill changes (the paper's window avoids "post-action states"); the skill's last
      // frame shows the change.
      const ConceptTruth window_end =
          EvaluateConcepts(model.layout(), model.WindowPose(states[k], skill, states[k + 1], kWindowFrames - 1));
      const ConceptTruth skill_end =
          EvaluateConcepts(model.layout(), model.WindowPose(states[k], skill, states[k + 1], kSkillFrames - 1));
      for (size_t c = 0; c < before.value.size(); ++c) {
        if (before.value[c] == after.value[c]) continue;
        EXPECT_EQ(window_end.value[c], before.value[c]) << t.id << " step " << k + 1 << " " << skill << " " << t.concepts[c];
      }
      if (before.value != after.value) {
        EXPECT_NE(skill_end.value, before.value) << t.id << " step " << k + 1 << " " << skill;
      }
      // The arm enters the view during the window.
      const ScenePose late = model.WindowPose(states[k], skill, states[k + 1], 40);
      EXPECT_LT(ArmFingertip(model.layout(), late.arm).x, kCropX1) << t.id << " step " << k + 1;
    }
  }
}

TEST(WindowTest, ScriptClockCoversTheWholeSkill) {
  EXPECT_EQ(SkillScriptTime(0), 0.f);
  EXPECT_LT(SkillScriptTime(kWindowFrames - 1), 16.f);
  EXPECT_EQ(SkillScriptTime(kWindowFrames), 16.f);
  EXPECT_EQ(SkillScriptTime(kSkillFrames - 1), 49.f);
  for (int f = 1; f < kSkillFrames; ++f) EXPECT_GT(SkillScriptTime(f), SkillScriptTime(f - 1)) << f;
}

TEST(WindowTest, TiltedAndPouringOnlyAfterTheWindow) {
  const TaskSpec& t = GetTask("coffee");
  const SceneModel model(t.task_id, NeutralVariation(t.task_id));
  const std::vector<State> states = ExpertStates(t);
  const int tilted = t.ConceptIndex("gooseneck_kettle_tilted"), pouring = t.ConceptIndex("gooseneck_kettle_pouring_to_funnel");
  for (int k : {1, 7, 8}) {  // the gooseneck pours in steps 2, 8, 9
    int n_tilted = 0, n_pouring = 0;
    for (int f = 0; f < kSkillFrames; ++f) {
      const ConceptTruth tr =
          EvaluateConcepts(model.layout(), model.WindowPose(states[k], t.expert_sequence[k], states[k + 1], f));
      n_tilted += tr.value[tilted];
      n_pouring += tr.value[pouring];
      if (f < kWindowFrames || f > kSkillFrames - 5) {
        EXPECT_EQ(tr.value[tilted], 0) << "step " << k + 1 << " frame " << f;
        EXPECT_EQ(tr.value[pouring], 0) << "step " << k + 1 << " frame " << f;
      }
    }
    EXPECT_GT(n_tilted, 10) << "step " << k + 1;
    EXPECT_GT(n_pouring, 6) << "step " << k + 1;
  }
}

TEST(VisibilityTest, TheArmHidesWhatItCovers) {
  const TaskSpec& t = GetTask("fruits-snacks");
  const SceneModel model(t.task_id, NeutralVariation(t.task_id));
  ScenePose p = model.RestPose(State::Initial(t.task_id));
  const ItemPose* orange = p.Find(ItemKind::kOrange);
  ASSERT_NE(orange, nullptr);
  const cv::Rect2f b = ItemBounds(*orange);
  // Forearm straight down through the orange.
  p.arm.wrist = cv::Point2f(b.x + b.width / 2, b.y - 10);
  p.arm.hand_deg = 0.f;
  EXPECT_GT(ArmOcclusion(model.layout(), p, *orange), kOccludedFraction);
  const ConceptTruth tr = EvaluateConcepts(model.layout(), p);
  EXPECT_EQ(tr.value[t.ConceptIndex("round_orange_object_on_counter")], 0);
  EXPECT_EQ(tr.value[t.ConceptIndex("round_yellow_object_on_counter")], 1);
}

TEST(VariationTest, DeterministicAndTheTestSplitIsUnseen) {
  for (const TaskSpec& t : AllTasks()) {
    for (uint64_t seed = 0; seed < 20; ++seed) {
      const Variation a = SampleVariation(t.task_id, Split::kTrain, seed);
      const Variation b = SampleVariation(t.task_id, Split::kTrain, seed);
      EXPECT_EQ(a.lighting.gain, b.lighting.gain);
      EXPECT_EQ(a.placement, b.placement);
      const Variation test = SampleVariation(t.task_id, Split::kTest, seed);
      EXPECT_TRUE(a.lighting.gain >= 0.9f && a.lighting.gain <= 1.1f);
      EXPECT_TRUE(test.lighting.gain < 0.9f || test.lighting.gain > 1.1f);
      EXPECT_GT(std::abs(test.lighting.temperature), 0.08f);
      for (const Distractor& d : a.distractors) EXPECT_LT(static_cast<int>(d.category), kNumTrainDistractorCategories);
      for (const Distractor& d : test.distractors) EXPECT_GE(static_cast<int>(d.category), kNumTrainDistractorCategories);
      EXPECT_LE(a.elongated_red_style, 1);
      EXPECT_GE(test.elongated_red_style, 2);
      for (int k = 0; k < kNumItemKinds; ++k) {
        EXPECT_LE(std::abs(a.placement[k].x), 12.f);
        EXPECT_GE(std::abs(test.placement[k].x), 12.f);
      }
    }
  }
}

TEST(LayoutTest, TaskObjectsStayInsideTheCentreSquare) {
  for (const TaskSpec& t : AllTasks()) {
    for (Split split : {Split::kTrain, Split::kTest}) {
      for (uint64_t seed = 0; seed < 6; ++seed) {
        const SceneModel model(t.task_id, SampleVariation(t.task_id, split, seed));
        const std::vector<State> states = ExpertStates(t);
        for (int k = 0; k < t.num_steps(); ++k) {
          for (int f = 0; f < kSkillFrames; f += 3) {
            const ScenePose p = model.WindowPose(states[k], t.expert_sequence[k], states[k + 1], f);
            for (const ItemPose& it : p.items) {
              const cv::Rect2f b = ItemBounds(it);
              EXPECT_GE(b.x, kCropX0) << t.id << " " << ItemName(it.kind) << " step " << k + 1 << " frame " << f;
              EXPECT_LE(b.x + b.width, kCropX1) << t.id << " " << ItemName(it.kind) << " step " << k + 1 << " frame " << f;
              EXPECT_GE(b.y, 0.f);
              EXPECT_LE(b.y + b.height, kFrameHeight);
            }
          }
        }
      }
    }
  }
}

TEST(LayoutTest, DistractorsNeverHideTaskObjectsAtDecisionFrames) {
  for (const TaskSpec& t : AllTasks()) {
    for (Split split : {Split::kTrain, Split::kTest}) {
      for (uint64_t seed = 0; seed < 10; ++seed) {
        const SceneModel model(t.task_id, SampleVariation(t.task_id, split, seed));
        for (const State& s : ExpertStates(t)) {
          const ScenePose p = model.RestPose(s);
          for (const ItemPose& d : p.items) {
            if (d.kind != ItemKind::kDistractor) continue;
            for (const ItemPose& it : p.items) {
              if (it.kind == ItemKind::kDistractor || it.depth > d.depth) continue;  // drawn after the distractor
              if (it.place == Place::kFridge || it.place == Place::kCabinet || it.place == Place::kMicrowave) continue;
              const cv::Rect2f a = ItemBounds(it), overlap = a & ItemBounds(d);
              EXPECT_LT(overlap.area(), 0.1f * a.area())
                  << t.id << " " << SplitName(split) << " seed " << seed << ": " << DistractorName(static_cast<DistractorCategory>(d.style))
                  << " hides " << ItemName(it.kind);
            }
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace concepttree::sim
