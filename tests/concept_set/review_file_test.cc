// The review file between an LLM's proposal and a frozen set: it round-trips, a typo in a field
// is refused rather than silently dropping an edit, and validation lists every problem at once.
// The paper's own finalized sets validate as review files once the review's additions are
// written down (objects the library does not name, names kept by exception).
#include "common/concept_set/review_file.h"

#include <map>

#include "common/concept_set/grammar.h"

#include "common/sim/task.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::concept_set {
namespace {

using ::testing::HasSubstr;

ReviewFile HeatBread() {
  ReviewFile f;
  f.task = "heat-bread";
  f.objects = {"bread", "microwave", "plate", "switch"};
  f.concepts = {{"microwave_door_open", "the microwave's door stands open", "", ""},
                {"bread_inside_microwave", "", "", ""},
                {"plate_contains_object", "", "kept: whether the plate holds anything is the cue", ""}};
  f.dropped = {{"bread_warm", "fits none"}};
  f.proposal = {{"model", "scripted"}, {"prompt_version", "ct-concepts-v1"}};
  return f;
}

TEST(ReviewFile, RoundTripsAndValidates) {
  ReviewFile f = HeatBread();
  const std::string text = FormatReviewFile(f);
  auto back = ParseReviewFile(text, "hb.json");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->task, "heat-bread");
  ASSERT_EQ(back->concepts.size(), 3u);
  EXPECT_EQ(back->concepts[0].description, "the microwave's door stands open");
  EXPECT_EQ(back->concepts[2].exception, "kept: whether the plate holds anything is the cue");
  ASSERT_EQ(back->dropped.size(), 1u);
  EXPECT_EQ(back->proposal["model"], "scripted");
  ASSERT_TRUE(ValidateReviewFile(*back).ok());
  EXPECT_EQ(back->concepts[0].type, "appliance_state");
  EXPECT_EQ(back->concepts[1].type, "spatial_relation");
  EXPECT_EQ(back->concepts[2].type, "exception");
  // Plain names are accepted for a hand-written file.
  auto plain = ParseReviewFile(
      R"({"format": "ct-concept-set-v1", "task": "t", "objects": ["fridge"], "concepts": ["fridge_door_open"]})", "p");
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_TRUE(ValidateReviewFile(*plain).ok());
}

TEST(ReviewFile, MalformedFilesAreNamed) {
  auto err = [](const std::string& text) { return std::string(ParseReviewFile(text, "c.json").status().message()); };
  EXPECT_THAT(err("{"), HasSubstr("c.json: not valid JSON"));
  EXPECT_THAT(err("[]"), HasSubstr("must be a JSON object"));
  EXPECT_THAT(err(R"({"task": "t", "concepts": []})"), HasSubstr("field 'format' is '', expected 'ct-concept-set-v1'"));
  EXPECT_THAT(err(R"({"format": "ct-concept-set-v1", "concepts": []})"), HasSubstr("missing field 'task'"));
  EXPECT_THAT(err(R"({"format": "ct-concept-set-v1", "task": "t", "concept": []})"),
              HasSubstr("unknown field 'concept'"));
  EXPECT_THAT(err(R"({"format": "ct-concept-set-v1", "task": "t", "concepts": [{"name": "a_visible", "descripton": ""}]})"),
              HasSubstr("c.json: concepts[0]: unknown field 'descripton'"));
  EXPECT_THAT(err(R"({"format": "ct-concept-set-v1", "task": "t", "concepts": [{"name": 3}]})"),
              HasSubstr("field 'name' must be a string, not number"));
  EXPECT_THAT(err(R"({"format": "ct-concept-set-v1", "task": "t", "concepts": {}})"),
              HasSubstr("field 'concepts' must be an array"));
}

TEST(ReviewFile, ValidationListsEveryProblem) {
  ReviewFile f = HeatBread();
  f.objects.push_back("Bad Object");
  f.concepts.push_back({"bread_warm", "", "", ""});
  f.concepts.push_back({"microwave_door_open", "", "", ""});
  f.concepts.push_back({"mango_visible", std::string(600, 'x'), "", ""});
  f.concepts.push_back({"Not_Snake", "", "kept anyway", ""});
  const absl::Status s = ValidateReviewFile(f);
  ASSERT_FALSE(s.ok());
  const std::string m(s.message());
  EXPECT_THAT(m, HasSubstr("heat-bread: 6 problem(s)"));
  EXPECT_THAT(m, HasSubstr("object 'Bad Object' is not a snake_case name"));
  EXPECT_THAT(m, HasSubstr("'bread_warm' fits none"));
  EXPECT_THAT(m, HasSubstr("keep it with an 'exception'"));
  EXPECT_THAT(m, HasSubstr("'microwave_door_open' is listed twice"));
  EXPECT_THAT(m, HasSubstr("'mango_visible': the description has 600 bytes; at most 500"));
  EXPECT_THAT(m, HasSubstr("'mango' is not an object of the task"));
  EXPECT_THAT(m, HasSubstr("'Not_Snake' is not snake_case"));
  ReviewFile empty;
  empty.task = "t";
  EXPECT_THAT(ValidateReviewFile(empty).message(), HasSubstr("the set has no concepts"));
}

// The paper's review, written down: the objects it added and the names it kept by exception.
TEST(ReviewFile, ThePapersFinalSetsValidateWithTheirReview) {
  const std::map<std::string, std::vector<std::string>> added = {
      {"cola", {"cup", "can", "milk_bottle"}}, {"coffee", {"table_surface"}}};
  const std::map<std::string, std::string> kept = {{"plate_contains_object", "the plate holds anything"},
                                                   {"fridge_open", "the fridge's door is open"}};
  for (const sim::TaskSpec& t : sim::AllTasks()) {
    ReviewFile f;
    f.task = t.id;
    auto objects = ObjectsOfSkills(t.skills);
    ASSERT_TRUE(objects.ok());
    f.objects.assign(objects->begin(), objects->end());
    if (added.count(t.id)) f.objects.insert(f.objects.end(), added.at(t.id).begin(), added.at(t.id).end());
    for (const std::string& c : t.concepts) f.concepts.push_back({c, "", kept.count(c) ? kept.at(c) : "", ""});
    EXPECT_TRUE(ValidateReviewFile(f).ok()) << ValidateReviewFile(f);
  }
}

}  // namespace
}  // namespace concepttree::concept_set
