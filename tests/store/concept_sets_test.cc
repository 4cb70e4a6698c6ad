// Store tests: concept sets, skill libraries and tasks (common/store/concept_sets.cc).
#include <string>
#include <vector>

#include "common/store/store.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::StoreTest;

v1::ConceptSet MakeConceptSet(const std::string& task, std::vector<std::string> names, int version = 0) {
  v1::ConceptSet s;
  s.set_task(task);
  s.set_version(version);
  for (const auto& n : names) {
    auto* c = s.add_concepts();
    c->set_name(n);
    c->set_description("is " + n + "?");
  }
  return s;
}

TEST_P(StoreTest, ConceptSetsAreVersionedListedAndFetched) {
  auto v1s = store_->PutConceptSet(MakeConceptSet("heat-bread", {"bread_inside_microwave", "microwave_door_open"}));
  ASSERT_OK(v1s);
  EXPECT_EQ(v1s->version(), 1);
  EXPECT_FALSE(v1s->frozen());
  auto v2s = store_->PutConceptSet(MakeConceptSet("heat-bread", {"bread_inside_microwave", "switch_on"}));
  ASSERT_OK(v2s);
  EXPECT_EQ(v2s->version(), 2);

  auto latest = store_->GetConceptSet("heat-bread", 0);
  ASSERT_OK(latest);
  EXPECT_EQ(latest->version(), 2);
  EXPECT_EQ(latest->concepts(1).name(), "switch_on");
  EXPECT_EQ(latest->concepts(1).description(), "is switch_on?");
  auto first = store_->GetConceptSet("heat-bread", 1);
  ASSERT_OK(first);
  EXPECT_TRUE(MessageDifferencer::Equals(*first, *v1s));

  auto all = store_->ListConceptSets("heat-bread");
  ASSERT_OK(all);
  ASSERT_EQ(all->size(), 2u);
  EXPECT_EQ((*all)[0].version(), 1);
  EXPECT_EQ((*all)[1].version(), 2);
  EXPECT_TRUE(store_->ListConceptSets("cola")->empty());

  EXPECT_EQ(store_->GetConceptSet("heat-bread", 3).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetConceptSet("cola", 0).status().code(), absl::StatusCode::kNotFound);

  // An unfrozen version can be replaced in place.
  auto replaced = store_->PutConceptSet(MakeConceptSet("heat-bread", {"a_b", "c_d", "e_f"}, 2));
  ASSERT_OK(replaced);
  EXPECT_EQ(replaced->concepts_size(), 3);
  // An explicit new version number is created as given.
  auto v7 = store_->PutConceptSet(MakeConceptSet("heat-bread", {"x_y"}, 7));
  ASSERT_OK(v7);
  EXPECT_EQ(store_->GetConceptSet("heat-bread", 0)->version(), 7);
}

TEST_P(StoreTest, FrozenConceptSetIsImmutable) {
  ASSERT_OK(store_->PutConceptSet(MakeConceptSet("cola", {"cola_in_hand", "fridge_door_open"})));
  auto frozen = store_->FreezeConceptSet("cola", 1);
  ASSERT_OK(frozen);
  EXPECT_TRUE(frozen->frozen());
  ASSERT_OK(store_->FreezeConceptSet("cola", 0));  // idempotent

  auto edit = store_->PutConceptSet(MakeConceptSet("cola", {"cola_in_hand"}, 1));
  EXPECT_EQ(edit.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(edit.status().message(), HasSubstr("frozen"));
  EXPECT_THAT(edit.status().message(), HasSubstr("new version"));
  EXPECT_EQ(store_->GetConceptSet("cola", 1)->concepts_size(), 2);

  // Retrying the identical frozen set is not a change.
  v1::ConceptSet same = MakeConceptSet("cola", {"cola_in_hand", "fridge_door_open"}, 1);
  same.set_frozen(true);
  ASSERT_OK(store_->PutConceptSet(same));

  // Edits go to a new version; a set can be frozen as it is stored.
  v1::ConceptSet next = MakeConceptSet("cola", {"cola_in_hand"});
  next.set_frozen(true);
  auto v2 = store_->PutConceptSet(next);
  ASSERT_OK(v2);
  EXPECT_EQ(v2->version(), 2);
  EXPECT_TRUE(v2->frozen());
}

TEST_P(StoreTest, ConceptSetValidationNamesTheField) {
  EXPECT_THAT(store_->PutConceptSet(MakeConceptSet("", {"a"})).status().message(), HasSubstr("concept_set.task"));
  auto dup = store_->PutConceptSet(MakeConceptSet("cola", {"a", "a"}));
  EXPECT_EQ(dup.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(dup.status().message(), HasSubstr("concept_set.concepts[1].name"));
  EXPECT_EQ(store_->PutConceptSet(MakeConceptSet("cola", {})).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->FreezeConceptSet("cola", 1).status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, SkillLibraryIsReplacedWholeAndTasksAreListed) {
  v1::SkillLibrary lib;
  lib.set_task("fruits-snacks");
  for (const char* n : {"open(fridge)", "move(mango, fridge)", "close(fridge)"}) {
    auto* s = lib.add_skills();
    s->set_name(n);
  }
  lib.mutable_skills(1)->set_verb("move");
  lib.mutable_skills(1)->add_args("mango");
  lib.mutable_skills(1)->add_args("fridge");
  lib.add_expert_sequence("open(fridge)");
  lib.add_expert_sequence("move(mango, fridge)");
  ASSERT_OK(store_->PutSkillLibrary(lib));
  auto got = store_->GetSkillLibrary("fruits-snacks");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(*got, lib));

  lib.add_expert_sequence("close(fridge)");
  ASSERT_OK(store_->PutSkillLibrary(lib));
  EXPECT_EQ(store_->GetSkillLibrary("fruits-snacks")->expert_sequence_size(), 3);

  lib.add_expert_sequence("pour(pot, cup)");
  auto bad = store_->PutSkillLibrary(lib);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.status().message(), HasSubstr("expert_sequence[3]"));
  EXPECT_EQ(store_->GetSkillLibrary("coffee").status().code(), absl::StatusCode::kNotFound);

  ASSERT_OK(store_->PutConceptSet(MakeConceptSet("cola", {"a_b"})));
  EXPECT_THAT(*store_->ListTasks(), ElementsAre("cola", "fruits-snacks"));
}

}  // namespace
}  // namespace concepttree::store
