// The naming grammar of paper App. A.1: every example the paper's prompt gives has its type;
// names outside the grammar, with unknown objects or not snake_case are refused with the
// reason; the simulator's four finalized sets (the paper's Table 5) are measured against the
// grammar over their own skill libraries.
#include "common/concept_set/grammar.h"

#include <cstdio>
#include <map>

#include "absl/strings/str_join.h"
#include "common/sim/task.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::concept_set {
namespace {

using ::testing::HasSubstr;

std::string TypeOf(std::string_view name, const ObjectVocabulary& objects) {
  absl::StatusOr<ConceptType> t = ClassifyConcept(name, objects);
  return t.ok() ? std::string(ConceptTypeName(*t)) : std::string(t.status().message());
}

TEST(Grammar, ThePapersExamplesHaveTheirTypes) {
  const ObjectVocabulary o = {"cup", "funnel", "pot", "milk_bottle", "fridge", "coffee_cup", "gooseneck_kettle",
                              "cabinet", "microwave", "plate", "bread"};
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"bread_visible", "visibility"},
      {"cup_on_surface", "spatial_relation"},
      {"bread_on_counter", "spatial_relation"},
      {"bread_on_plate", "spatial_relation"},
      {"funnel_above_pot", "spatial_relation"},
      {"milk_bottle_inside_fridge", "spatial_relation"},
      {"cup_empty", "container_state"},
      {"coffee_cup_contains_liquid", "container_state"},
      {"coffee_cup_contains_dark_liquid", "container_state"},
      {"gooseneck_kettle_upright", "object_state"},
      {"gooseneck_kettle_tilted", "object_state"},
      {"gooseneck_kettle_pouring_to_funnel", "interaction_proxy"},
      {"fridge_door_open", "appliance_state"},
      {"microwave_door_open", "appliance_state"},
      {"any_object_on_counter", "generic_group"},
      {"any_object_inside_fridge", "generic_group"},
      {"object_inside_cabinet", "generic_group"},
      {"object_on_plate", "generic_group"},
      {"round_orange_object_on_counter", "shape_appearance"},
      {"elongated_red_object_on_counter", "shape_appearance"},
      {"small_light_box_on_counter", "shape_appearance"},
      {"round_object_inside_fridge", "shape_appearance"},
      {"box_object_inside_cabinet", "shape_appearance"},
  };
  for (const auto& [name, type] : cases) EXPECT_EQ(TypeOf(name, o), type) << name;
}

TEST(Grammar, NamesOutsideTheGrammarAreRefusedWithTheReason) {
  const ObjectVocabulary o = {"bread", "microwave", "plate", "milk_bottle"};
  EXPECT_THAT(TypeOf("Bread_visible", o), HasSubstr("is not snake_case"));
  EXPECT_THAT(TypeOf("bread__visible", o), HasSubstr("is not snake_case"));
  EXPECT_THAT(TypeOf("bread_visible_", o), HasSubstr("is not snake_case"));
  EXPECT_THAT(TypeOf("", o), HasSubstr("is not snake_case"));
  EXPECT_THAT(TypeOf("bread_warm", o), HasSubstr("'bread_warm' fits none of the grammar's concept types"));
  EXPECT_THAT(TypeOf("microwave_running", o), HasSubstr("fits none"));
  EXPECT_THAT(TypeOf("mango_visible", o),
              HasSubstr("has the shape of a visibility concept but 'mango' is not an object of the task "
                        "(objects: bread, microwave, milk_bottle, plate)"));
  EXPECT_THAT(TypeOf("mango_inside_oven", o), HasSubstr("'mango', 'oven' are not objects"));
  EXPECT_THAT(TypeOf("milk_inside_microwave", o), HasSubstr("'milk' is not an object"));
  EXPECT_EQ(TypeOf("milk_bottle_inside_microwave", o), "spatial_relation");
  EXPECT_THAT(TypeOf("round_magenta_object_on_counter", o), HasSubstr("is not an object"));
}

TEST(Grammar, ObjectsComeFromTheSkillArguments) {
  auto o = ObjectsOfSkills({"open(fridge)", "move(milk_bottle, fridge)", "pour(cola, ice_cup)"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(absl::StrJoin(*o, ","), "cola,fridge,ice_cup,milk_bottle");
  EXPECT_THAT(ObjectsOfSkills({"open fridge"}).status().message(), HasSubstr("'open fridge' is not of the form verb("));
  EXPECT_THAT(ObjectsOfSkills({"move(Milk, fridge)"}).status().message(),
              HasSubstr("argument 'Milk' that is not a snake_case object name"));
}

// Measured: which of the paper's finalized names fit the grammar over the task's own skill
// library (the paper's review kept names the grammar does not produce: docs/LABELING.md).
TEST(Grammar, ThePapersFinalSetsAgainstTheirSkillLibraries) {
  std::map<std::string, std::vector<std::string>> outside;
  for (const sim::TaskSpec& t : sim::AllTasks()) {
    auto objects = ObjectsOfSkills(t.skills);
    ASSERT_TRUE(objects.ok()) << objects.status();
    for (const std::string& c : t.concepts) {
      if (!ClassifyConcept(c, *objects).ok()) outside[t.id].push_back(c);
    }
    std::printf("%-14s %2zu of %2zu names fit; outside: %s\n", t.id.c_str(), t.concepts.size() - outside[t.id].size(),
                t.concepts.size(), absl::StrJoin(outside[t.id], ", ").c_str());
  }
  EXPECT_TRUE(outside["fruits-snacks"].empty());
  EXPECT_THAT(outside["heat-bread"], ::testing::ElementsAre("plate_contains_object"));
  EXPECT_THAT(outside["coffee"], ::testing::ElementsAre("funnel_above_table_surface"));
  EXPECT_THAT(outside["cola"], ::testing::Contains("fridge_open"));
}

}  // namespace
}  // namespace concepttree::concept_set
