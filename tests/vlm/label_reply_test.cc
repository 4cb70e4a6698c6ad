// The concept-label answer's validation and the prompt it answers (common/vlm).
#include "common/vlm/label_reply.h"

#include "common/vlm/label_prompt.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::vlm {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

const std::vector<std::string> kNames = {"door_open", "cup_visible", "cup_on_plate"};

std::string Reason(absl::string_view reply) {
  absl::StatusOr<std::vector<uint8_t>> r = ParseLabelReply(reply, kNames);
  EXPECT_FALSE(r.ok()) << reply;
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  return std::string(r.status().message());
}

TEST(LabelReply, AValidObjectGivesTheValuesInConceptOrder) {
  EXPECT_THAT(*ParseLabelReply(R"({"cup_on_plate": 1, "door_open": 0, "cup_visible": 1})", kNames), ElementsAre(0, 1, 1));
  EXPECT_THAT(*ParseLabelReply("  \n{\"door_open\":1,\"cup_visible\":0,\"cup_on_plate\":0}\n", kNames),
              ElementsAre(1, 0, 0));
}

TEST(LabelReply, OneCodeFenceIsRemoved) {
  EXPECT_THAT(*ParseLabelReply("```json\n{\"door_open\": 1, \"cup_visible\": 1, \"cup_on_plate\": 0}\n```", kNames),
              ElementsAre(1, 1, 0));
  EXPECT_THAT(*ParseLabelReply("```\n{\"door_open\": 0, \"cup_visible\": 0, \"cup_on_plate\": 1}```", kNames),
              ElementsAre(0, 0, 1));
  EXPECT_THAT(Reason("```json\n{\"door_open\": 1"), HasSubstr("unclosed code fence"));
}

TEST(LabelReply, EveryOtherShapeIsRefusedWithItsReason) {
  EXPECT_THAT(Reason(""), HasSubstr("empty"));
  EXPECT_THAT(Reason("{\"door_open\": 1, "), HasSubstr("not valid JSON"));
  EXPECT_THAT(Reason("The door is open."), HasSubstr("not valid JSON"));
  EXPECT_THAT(Reason("[1, 0, 1]"), HasSubstr("JSON array, not an object"));
  EXPECT_THAT(Reason(R"({"door_open": 1, "cup_visible": 0})"), HasSubstr("missing concept 'cup_on_plate'"));
  EXPECT_THAT(Reason(R"({"door_open": 1, "cup_visible": 0, "cup_on_plate": 0, "mug_visible": 1})"),
              HasSubstr("unknown concept 'mug_visible'"));
  EXPECT_THAT(Reason(R"({"door_open": 2, "cup_visible": 0, "cup_on_plate": 0})"),
              HasSubstr("concept 'door_open' is 2; the value must be the integer 0 or 1"));
  EXPECT_THAT(Reason(R"({"door_open": "yes", "cup_visible": 0, "cup_on_plate": 0})"), HasSubstr("is \"yes\""));
  EXPECT_THAT(Reason(R"({"door_open": true, "cup_visible": 0, "cup_on_plate": 0})"), HasSubstr("is true"));
  EXPECT_THAT(Reason(R"({"door_open": 1.0, "cup_visible": 0, "cup_on_plate": 0})"), HasSubstr("is 1.0"));
  EXPECT_THAT(Reason(R"({"door_open": -1, "cup_visible": 0, "cup_on_plate": 0})"), HasSubstr("is -1"));
  EXPECT_THAT(Reason(R"({"door_open": null, "cup_visible": 0, "cup_on_plate": 0})"), HasSubstr("is null"));
  EXPECT_THAT(Reason(std::string(kMaxLabelReplyBytes + 1, ' ')), HasSubstr("at most 65536 are read"));
  EXPECT_THAT(Reason(absl::StrCat("{\"", std::string(200, 'x'), "\": 1}")), HasSubstr("xxx..."));  // cut in the message
}

TEST(LabelPrompt, NamesEveryConceptAndTheStrictFormat) {
  const LabelPrompt p = BuildLabelPrompt({{"door_open", "the fridge door stands open"}, {"cup_visible", ""}});
  EXPECT_EQ(p.version, kLabelPromptVersion);
  EXPECT_THAT(p.system, HasSubstr("not sure, answer 0"));
  EXPECT_THAT(p.user, HasSubstr("- \"door_open\": the fridge door stands open\n"));
  EXPECT_THAT(p.user, HasSubstr("- \"cup_visible\"\n"));
  EXPECT_THAT(p.user, HasSubstr("{\"door_open\": 0 or 1, \"cup_visible\": 0 or 1}"));
}

}  // namespace
}  // namespace concepttree::vlm
