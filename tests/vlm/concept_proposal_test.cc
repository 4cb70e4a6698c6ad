// Concept-set proposal (paper App. A.1) against a scripted OpenAI-compatible server: the prompt
// carries the task, its skill library, expert sequence and objects; candidates outside the
// grammar, with unknown objects or given twice are dropped with the reason; an answer with no
// usable candidate is asked again with the reason; transport failures behave as for labels.
#include "common/vlm/concept_proposal.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/vlm/scripted_server.h"

namespace concepttree::vlm {
namespace {

using ::testing::HasSubstr;
using vlm_testing::Completion;
using vlm_testing::ScriptedServer;

const char kAnswer[] = R"({"concepts": [
  {"name": "microwave_door_open", "description": "the microwave door stands open"},
  {"name": "bread_inside_microwave", "description": "the bread is in the microwave"},
  "bread_on_plate",
  {"name": "bread_on_plate"},
  {"name": "bread_warm", "description": "the bread is warm"},
  {"name": "toaster_visible"},
  {"name": "Plate Visible"}
]})";

ProposalInput HeatBread() {
  return {.task = "heat-bread",
          .description = "warm the bread in the microwave and put it on the plate",
          .skills = {"open(microwave)", "close(microwave)", "set(switch)", "move(bread, microwave)",
                     "move(bread, plate)"},
          .expert_sequence = {"open(microwave)", "move(bread, microwave)", "close(microwave)"}};
}

absl::StatusOr<Proposal> Propose(const std::string& base_url, std::vector<double>* sleeps = nullptr) {
  ChatClient client({.base_url = base_url, .api_key = "sk-test"});
  AskHooks hooks;
  hooks.sleep = [sleeps](double s) {
    if (sleeps) sleeps->push_back(s);
  };
  std::atomic<bool> json_mode{true};
  hooks.json_mode = &json_mode;
  return ProposeConcepts(client, "scripted-llm", HeatBread(), {}, hooks);
}

TEST(ConceptProposal, KeepsTheGrammarsNamesAndSaysWhyTheOthersWentAway) {
  ScriptedServer server(kAnswer);
  auto p = Propose(server.base_url());
  ASSERT_TRUE(p.ok()) << p.status();
  ASSERT_EQ(p->file.concepts.size(), 3u);
  EXPECT_EQ(p->file.concepts[0].name, "microwave_door_open");
  EXPECT_EQ(p->file.concepts[0].type, "appliance_state");
  EXPECT_EQ(p->file.concepts[0].description, "the microwave door stands open");
  EXPECT_EQ(p->file.concepts[2].name, "bread_on_plate");
  ASSERT_EQ(p->file.dropped.size(), 4u);
  EXPECT_EQ(p->file.dropped[0].reason, "a duplicate");
  EXPECT_THAT(p->file.dropped[1].reason, HasSubstr("'bread_warm' fits none"));
  EXPECT_THAT(p->file.dropped[2].reason, HasSubstr("'toaster' is not an object of the task"));
  EXPECT_THAT(p->file.dropped[3].reason, HasSubstr("is not snake_case"));
  EXPECT_EQ(p->file.objects, (std::vector<std::string>{"bread", "microwave", "plate", "switch"}));
  EXPECT_EQ(p->file.proposal["prompt_version"], kProposalPromptVersion);
  EXPECT_EQ(p->file.proposal["model"], "scripted-vlm");
  EXPECT_EQ(p->file.proposal["prompt_tokens"], 120);

  const auto requests = server.requests();
  ASSERT_EQ(requests.size(), 1u);
  const nlohmann::json body = nlohmann::json::parse(requests[0].body);
  EXPECT_EQ(body["model"], "scripted-llm");
  EXPECT_EQ(body["response_format"]["type"], "json_object");
  const std::string user = body["messages"][1]["content"].dump();
  EXPECT_THAT(user, HasSubstr("Skill library: open(microwave); close(microwave); set(switch)"));
  EXPECT_THAT(user, HasSubstr("Expert sequence: open(microwave) -> move(bread, microwave)"));
  EXPECT_THAT(user, HasSubstr("Objects: bread, microwave, plate, switch"));
  EXPECT_THAT(body["messages"][0]["content"].dump(), HasSubstr("A_pouring_to_B"));
  EXPECT_EQ(requests[0].get_header_value("Authorization"), "Bearer sk-test");
}

TEST(ConceptProposal, AFencedAnswerIsAccepted) {
  ScriptedServer server(kAnswer);
  server.Then({200, Completion("```json\n{\"concepts\": [\"bread_visible\"]}\n```")});
  auto p = Propose(server.base_url());
  ASSERT_TRUE(p.ok()) << p.status();
  ASSERT_EQ(p->file.concepts.size(), 1u);
  EXPECT_EQ(p->file.concepts[0].type, "visibility");
}

TEST(ConceptProposal, AnAnswerWithoutUsableCandidatesIsAskedAgainWithTheReason) {
  ScriptedServer server(kAnswer);
  server.Then({200, Completion(R"({"concepts": ["bread_warm", "toaster_visible"]})")});
  auto p = Propose(server.base_url());
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->asked.requests, 2);
  const auto requests = server.requests();
  ASSERT_EQ(requests.size(), 2u);
  const nlohmann::json second = nlohmann::json::parse(requests[1].body);
  EXPECT_THAT(second["messages"].back()["content"].dump(),
              HasSubstr("That answer was rejected: none of the 2 candidates fits the naming grammar"));
}

TEST(ConceptProposal, AnswersThatStayInvalidFailWithTheReason) {
  ScriptedServer server(kAnswer);
  server.Then({200, Completion("here are some concepts: bread_visible")});
  server.Then({200, Completion(R"({"names": ["bread_visible"]})")});
  auto p = Propose(server.base_url());
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(p.status().message(), HasSubstr("invalid answer: the reply has no array 'concepts'"));
}

TEST(ConceptProposal, TransportFailuresAreRetriedOrNamed) {
  {
    ScriptedServer server(kAnswer);
    server.Then({429, R"({"error": "slow down"})", "application/json", "2"});
    server.Then({503, "busy", "text/plain"});
    std::vector<double> sleeps;
    auto p = Propose(server.base_url(), &sleeps);
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_EQ(p->asked.requests, 3);
    EXPECT_EQ(sleeps, (std::vector<double>{2.0, 0.5}));
  }
  {
    ScriptedServer server(kAnswer);
    server.Then({401, R"({"error": {"message": "invalid api key"}})"});
    auto p = Propose(server.base_url());
    EXPECT_EQ(p.status().code(), absl::StatusCode::kUnauthenticated);
    EXPECT_EQ(server.requests().size(), 1u);
  }
}

TEST(ConceptProposal, ALibraryThatDoesNotParseIsRefusedBeforeAnyRequest) {
  ScriptedServer server(kAnswer);
  ChatClient client({.base_url = server.base_url()});
  ProposalInput in = HeatBread();
  in.skills.push_back("heat the bread");
  auto p = ProposeConcepts(client, "m", in, {}, {});
  EXPECT_THAT(p.status().message(), HasSubstr("skill 'heat the bread' is not of the form verb(object, ...)"));
  EXPECT_TRUE(server.requests().empty());
}

}  // namespace
}  // namespace concepttree::vlm
