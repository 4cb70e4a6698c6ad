// A task's concept set from an LLM's candidates to a frozen version, from the command line
// (issue 11 item 3): `ctree concepts propose` against a scripted OpenAI-compatible server
// writes the review file (candidates outside the grammar dropped with the reason) and never
// overwrites a review; `validate` lists every problem of an edited file; `freeze` stores the
// reviewed set as the next frozen version once; `list` shows the versions. The store runs as a
// process on loopback.
#include <sys/wait.h>

#include <filesystem>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/services/local_stack.h"
#include "tests/vlm/scripted_server.h"

namespace concepttree {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

std::pair<int, std::string> Ctree(const std::vector<std::string>& args) { return testing::RunCtree(args); }

// Appends the store's address to a ctree command line.
auto WithStore(const std::string& address) {
  return [address](std::vector<std::string> args) {
    args.insert(args.end(), {"--store", address});
    return args;
  };
}

const char kCandidates[] = R"({"concepts": [
  {"name": "microwave_door_open", "description": "the microwave's door stands open"},
  {"name": "bread_inside_microwave", "description": "the bread lies in the microwave"},
  {"name": "bread_on_plate", "description": "the bread lies on the plate"},
  {"name": "bread_warm", "description": "the bread is warm"},
  {"name": "toaster_visible", "description": "a toaster is in view"}
]})";

TEST(ConceptsCli, ProposeReviewValidateFreeze) {
  auto s = testing::LocalStack::Start({"store"});
  ASSERT_TRUE(s.ok()) << s.status();
  std::unique_ptr<testing::LocalStack> stack = *std::move(s);
  const auto with = WithStore(stack->Address("store"));
  vlm_testing::ScriptedServer llm(kCandidates);
  const std::string file = (fs::path(stack->data_dir()) / "concepts-heat-bread.json").string();

  auto [code, out] = Ctree(with({"store", "init-task", "--task", "heat-bread"}));
  ASSERT_EQ(code, 0) << out;
  std::tie(code, out) = Ctree(with({"concepts", "propose", "--task", "heat-bread", "--endpoint", llm.base_url(),
                                    "--model", "scripted-llm", "--out", file}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("3 candidate concepts for heat-bread (2 dropped), 1 request(s), 120 + 30 tokens"));
  EXPECT_THAT(out, HasSubstr("dropped bread_warm: 'bread_warm' fits none of the grammar's concept types"));
  EXPECT_THAT(out, HasSubstr("dropped toaster_visible: 'toaster_visible' has the shape of a visibility concept but "
                             "'toaster' is not an object of the task (objects: bread, microwave, plate, switch)"));
  const nlohmann::json request = nlohmann::json::parse(llm.requests().at(0).body);
  EXPECT_THAT(request["messages"][1]["content"].dump(), HasSubstr("Expert sequence: open(microwave) -> "));

  // A review in the file is never overwritten.
  std::tie(code, out) = Ctree(with({"concepts", "propose", "--task", "heat-bread", "--endpoint", llm.base_url(),
                                    "--model", "scripted-llm", "--out", file}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("exists (a review may be in it)"));

  std::tie(code, out) = Ctree({"concepts", "validate", file});
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("task heat-bread, 3 concepts over 4 objects, valid"));
  EXPECT_THAT(out, HasSubstr("microwave_door_open"));

  // The reviewer's edits: one concept kept by exception, one typo.
  nlohmann::json review;
  std::ifstream(file) >> review;
  review["concepts"].push_back({{"name", "plate_contains_object"}, {"exception", "the plate's load is the cue"}});
  review["concepts"].push_back({{"name", "plate_visble"}});
  std::ofstream(file) << review.dump(2);
  std::tie(code, out) = Ctree({"concepts", "validate", file});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("'plate_visble' fits none of the grammar's concept types"));
  std::tie(code, out) = Ctree(with({"concepts", "freeze", file}));
  EXPECT_NE(code, 0) << "an invalid review is not stored";
  review["concepts"].erase(review["concepts"].size() - 1);
  std::ofstream(file) << review.dump(2);

  std::tie(code, out) = Ctree(with({"concepts", "freeze", file}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("task heat-bread: concept set version 2 frozen (4 concepts)"));
  std::tie(code, out) = Ctree(with({"concepts", "freeze", file}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("these 4 concepts are already frozen as version 2"));
  std::tie(code, out) = Ctree(with({"concepts", "list", "--task", "heat-bread"}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("v1   frozen  11 concepts: microwave_door_open, bread_visible"));
  EXPECT_THAT(out, HasSubstr("v2   frozen   4 concepts: microwave_door_open, bread_inside_microwave, bread_on_plate, "
                             "plate_contains_object"));

  // Bad input is named.
  std::tie(code, out) = Ctree({"concepts", "validate", (fs::path(stack->data_dir()) / "missing.json").string()});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("missing.json"));
  std::tie(code, out) = Ctree(with({"concepts", "propose", "--task", "no-such-task", "--endpoint", llm.base_url(),
                                    "--model", "m", "--out", file + ".2"}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("no-such-task"));
  std::tie(code, out) = Ctree(with({"concepts", "propose", "--task", "heat-bread", "--endpoint", "ftp://x", "--model",
                                    "m", "--out", file + ".3"}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("ftp://x"));
  EXPECT_FALSE(fs::exists(file + ".3"));
}

// A lab's own task: its skill library from a file, read back; bad files are named.
TEST(ConceptsCli, ALabsSkillLibraryFromAFile) {
  auto s = testing::LocalStack::Start({"store"});
  ASSERT_TRUE(s.ok()) << s.status();
  std::unique_ptr<testing::LocalStack> stack = *std::move(s);
  const auto with = WithStore(stack->Address("store"));
  const fs::path dir(stack->data_dir());
  std::ofstream(dir / "skills.json") << R"j({"skills": ["open(cabinet)", "move(mug, cabinet)", "close(cabinet)"],
    "expert_sequence": ["open(cabinet)", "move(mug, cabinet)", "close(cabinet)"], "max_depth": 5})j";
  auto [code, out] = Ctree(with({"store", "put-skills", "--task", "mug-away", "--skills", (dir / "skills.json").string()}));
  ASSERT_EQ(code, 0) << out;
  std::tie(code, out) = Ctree(with({"store", "skills", "--task", "mug-away"}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("task mug-away: 3 skills: open(cabinet); move(mug, cabinet); close(cabinet)"));
  EXPECT_THAT(out, HasSubstr("expert sequence: open(cabinet) -> move(mug, cabinet) -> close(cabinet)"));
  EXPECT_THAT(out, HasSubstr("lambda 0.1 (unset), max depth 5"));

  std::ofstream(dir / "typo.json") << R"j({"skill": ["open(cabinet)"]})j";
  std::tie(code, out) = Ctree(with({"store", "put-skills", "--task", "t2", "--skills", (dir / "typo.json").string()}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("unknown field 'skill'"));
  std::ofstream(dir / "bad.json") << R"j({"skills": ["open cabinet"]})j";
  std::tie(code, out) = Ctree(with({"store", "put-skills", "--task", "t2", "--skills", (dir / "bad.json").string()}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("skill 'open cabinet' is not of the form verb(object, ...)"));
  std::ofstream(dir / "seq.json") << R"j({"skills": ["open(cabinet)"], "expert_sequence": ["close(cabinet)"]})j";
  std::tie(code, out) = Ctree(with({"store", "put-skills", "--task", "t2", "--skills", (dir / "seq.json").string()}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("'close(cabinet)' is not one of the library's skills"));
  std::tie(code, out) = Ctree(with({"store", "skills", "--task", "t2"}));
  EXPECT_NE(code, 0) << "nothing was stored for t2";
}

}  // namespace
}  // namespace concepttree
