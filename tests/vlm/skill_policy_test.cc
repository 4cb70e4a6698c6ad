// The VLM-policy baseline's asking and parsing: one library skill per answer (spacing inside
// the parentheses is not significant), anything else asked again with the reason and then no
// skill; with history the previous frame goes first.
#include "common/vlm/skill_policy.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/vlm/scripted_server.h"

namespace concepttree::vlm {
namespace {

using ::testing::HasSubstr;
using vlm_testing::Completion;
using vlm_testing::ScriptedServer;

const std::vector<std::string> kSkills = {"open(microwave)", "close(microwave)", "move(bread, plate)"};

std::string Why(const std::string& content) {
  return std::string(ParsePolicyReply(content, kSkills).status().message());
}

TEST(SkillPolicy, ParsesOneSkillOfTheLibrary) {
  EXPECT_EQ(*ParsePolicyReply(R"j({"skill": "close(microwave)"})j", kSkills), "close(microwave)");
  EXPECT_EQ(*ParsePolicyReply(R"j({"skill": "move(bread,plate)"})j", kSkills), "move(bread, plate)");
  EXPECT_EQ(*ParsePolicyReply("```json\n{\"skill\": \"open(microwave)\"}\n```", kSkills), "open(microwave)");
  EXPECT_THAT(Why(R"j({"skill": "heat(bread)"})j"), HasSubstr("'heat(bread)' is not a skill of the library"));
  EXPECT_THAT(Why(R"j({"action": "open(microwave)"})j"), HasSubstr("no field 'skill'"));
  EXPECT_THAT(Why(R"j({"skill": 3})j"), HasSubstr("'skill' is a JSON number"));
  EXPECT_THAT(Why(R"j({"skill": "open(microwave)", "why": "door shut"})j"), HasSubstr("only the field 'skill'"));
  EXPECT_THAT(Why("open(microwave)"), HasSubstr("not valid JSON"));
}

TEST(SkillPolicy, SendsTheFramesAndRetriesAnInvalidAnswer) {
  ScriptedServer server(R"j({"skill": "close(microwave)"})j");
  server.Then({200, Completion(R"j({"skill": "toast(bread)"})j")});
  ChatClient client({.base_url = server.base_url()});
  VlmSkillPolicy policy(&client, "vlm", {.task = "Heat-Bread", .skills = kSkills}, {}, {});
  const SkillChoice c = policy.Choose("current-png", "previous-png");
  ASSERT_TRUE(c.asked.status.ok()) << c.asked.status;
  EXPECT_EQ(c.skill, "close(microwave)");
  EXPECT_EQ(c.asked.requests, 2);
  const auto requests = server.requests();
  ASSERT_EQ(requests.size(), 2u);
  const nlohmann::json first = nlohmann::json::parse(requests[0].body);
  ASSERT_EQ(first["messages"].size(), 3u);  // system, previous frame, current frame
  EXPECT_THAT(first["messages"][0]["content"].dump(), HasSubstr("open(microwave); close(microwave); move(bread, plate)"));
  EXPECT_THAT(first["messages"][1]["content"][0]["text"].dump(), HasSubstr("previous step"));
  EXPECT_THAT(first["messages"][2]["content"][1]["image_url"]["url"].get<std::string>(),
              HasSubstr("data:image/png;base64,"));
  const nlohmann::json second = nlohmann::json::parse(requests[1].body);
  EXPECT_THAT(second["messages"].back()["content"].dump(),
              HasSubstr("That answer was rejected: 'toast(bread)' is not a skill of the library"));

  ScriptedServer bad(R"j({"skill": "fly()"})j");
  ChatClient bad_client({.base_url = bad.base_url()});
  VlmSkillPolicy bad_policy(&bad_client, "vlm", {.task = "Heat-Bread", .skills = kSkills}, {}, {});
  const SkillChoice none = bad_policy.Choose("png", "");
  EXPECT_FALSE(none.asked.status.ok());
  EXPECT_TRUE(none.skill.empty());
  EXPECT_EQ(nlohmann::json::parse(bad.requests()[0].body)["messages"].size(), 2u);  // no previous frame
}

}  // namespace
}  // namespace concepttree::vlm
