// Store tests: decisions, interventions and overrides (common/store/decisions.cc) and
// the audit query (common/store/audit.cc).
#include <atomic>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "common/model/path_confidence.h"
#include "common/store/store.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "absl/strings/match.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::Step;
using testing::StoreTest;
using testing::Ts;

// ----------------------------------------------------------------------------------------
// Decisions

TEST_P(StoreTest, DecisionsRoundTripEveryField) {
  AddModel("m1");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t frame = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)", "open(fridge)");
  d.set_episode_id("ep-1");
  d.set_frame_id(frame);
  *d.mutable_path()->add_steps() = Step(3, "mango_in_fridge", 0.25, 0.1, v1::CONCEPT_COPY_HISTORY);
  d.mutable_time()->set_nanos(123456789);
  auto* p2 = d.add_leaf_distribution();
  p2->set_skill("close(fridge)");
  p2->set_probability(0.25);
  d.set_path_confidence(model::PathConfidence(d.path()));  // as the policy writes it
  auto put = store_->PutDecision(d);
  ASSERT_OK(put);
  EXPECT_TRUE(MessageDifferencer::Equals(*put, d));
  auto got = store_->GetDecision("d-1");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(*got, d)) << got->DebugString();

  // Id and time assigned when absent.
  v1::Decision anon = MakeDecision("", 0, "close(fridge)");
  anon.clear_time();
  auto a = store_->PutDecision(anon);
  ASSERT_OK(a);
  EXPECT_THAT(a->decision_id(), ::testing::MatchesRegex("[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}"));
  EXPECT_GE(a->time().seconds(), 1700000000);
  EXPECT_TRUE(store_->GetDecision(a->decision_id()).ok());

  EXPECT_EQ(store_->PutDecision(d).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->GetDecision("nope").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, DecisionForeignKeysAreCheckedWithClearErrors) {
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)");
  auto no_model = store_->PutDecision(d);
  EXPECT_EQ(no_model.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(no_model.status().message(), HasSubstr("model 'm1' is not registered"));
  AddModel("m1");
  d.set_frame_id(42);
  auto no_frame = store_->PutDecision(d);
  EXPECT_EQ(no_frame.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(no_frame.status().message(), HasSubstr("frame 42"));
  d.set_frame_id(0);
  d.mutable_path()->mutable_steps(0)->clear_concept_name();
  EXPECT_THAT(store_->PutDecision(d).status().message(), HasSubstr("decision.path.steps[0].concept_name"));
  d.clear_path();
  d.clear_skill();
  EXPECT_EQ(store_->PutDecision(d).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetDecision("d-1").status().code(), absl::StatusCode::kNotFound);
}

// A decision's episode is the run the policy decided in: live runs need not be stored.
TEST_P(StoreTest, DecisionsOfALiveRunNeedNoStoredEpisode) {
  AddModel("m1");
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)");
  d.set_episode_id("live-run-7");
  ASSERT_OK(store_->PutDecision(d));
  EXPECT_THAT(Ids(AuditAll({.episode_id = "live-run-7"})), ElementsAre("d-1"));
  EXPECT_EQ(store_->GetDecision("d-1")->episode_id(), "live-run-7");
}

// A decision made before ingest stored its frame names the frame's stream position; the store
// links the two when the second arrives, in either order (schema v6).
TEST_P(StoreTest, ADecisionIsLinkedToItsFrameWhicheverIsStoredFirst) {
  AddModel("m1");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  auto named = [this](const std::string& id, int64_t sequence) {
    v1::Decision d = MakeDecision(id, 1700000500, "open(fridge)");
    d.set_episode_id("ep-1");
    d.set_robot_id("panda-1");
    d.set_camera_id("side");
    d.set_frame_sequence(sequence);
    return d;
  };
  // The decision first (it did not wait for the store), then its frame.
  ASSERT_OK(store_->PutDecision(named("d-early", 7)));
  EXPECT_EQ(store_->GetDecision("d-early")->frame_id(), 0);
  const int64_t f7 = store_->PutFrame(MakeFrame("ep-1", 7, 0, 0))->frame_id();
  auto early = store_->GetDecision("d-early");
  ASSERT_TRUE(early.ok()) << early.status();
  EXPECT_EQ(early->frame_id(), f7);
  EXPECT_EQ(early->camera_id(), "side");
  EXPECT_EQ(early->frame_sequence(), 7);
  // The frame first, then a decision naming it.
  const int64_t f8 = store_->PutFrame(MakeFrame("ep-1", 8, 0, 1))->frame_id();
  ASSERT_OK(store_->PutDecision(named("d-late", 8)));
  EXPECT_EQ(store_->GetDecision("d-late")->frame_id(), f8);
  // Another robot's frame at the same sequence, or another episode's, links nothing.
  ASSERT_OK(store_->PutDecision(named("d-none", 9)));
  v1::Frame other = MakeFrame("ep-1", 9, 0, 2);
  other.set_robot_id("panda-2");
  ASSERT_OK(store_->PutFrame(other));
  EXPECT_EQ(store_->GetDecision("d-none")->frame_id(), 0);
  EXPECT_TRUE(store_->GetDecision("d-none")->has_frame_sequence());
  // A decision from concepts names no frame.
  ASSERT_OK(store_->PutDecision(MakeDecision("d-concepts", 1700000600, "open(fridge)")));
  EXPECT_FALSE(store_->GetDecision("d-concepts")->has_frame_sequence());
}

// ----------------------------------------------------------------------------------------
// Interventions and overrides

TEST_P(StoreTest, InterventionsAndOverridesAreLinkedToTheirDecision) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  EXPECT_FALSE(store_->GetDecision("d-1")->intervened());

  v1::Intervention iv;
  iv.set_decision_id("d-1");
  auto* e = iv.add_edits();
  e->set_concept_name("door_open");
  e->set_value(0.0);
  *iv.mutable_new_path()->add_steps() = Step(0, "door_open", 0.5, 0.0);
  iv.mutable_new_path()->set_leaf(1);
  iv.set_new_skill("close(fridge)");
  iv.set_operator_id("alice");
  auto put = store_->PutIntervention(iv);
  ASSERT_OK(put);
  EXPECT_FALSE(put->intervention_id().empty());
  EXPECT_EQ(put->edits(0).copy(), v1::CONCEPT_COPY_CURRENT);  // the default copy
  v1::Intervention second = iv;
  second.set_intervention_id("iv-2");
  second.mutable_edits(0)->set_copy(v1::CONCEPT_COPY_HISTORY);
  ASSERT_OK(store_->PutIntervention(second));
  EXPECT_TRUE(store_->GetDecision("d-1")->intervened());

  auto list = store_->ListInterventions("d-1");
  ASSERT_OK(list);
  ASSERT_EQ(list->size(), 2u);
  EXPECT_TRUE(MessageDifferencer::Equals((*list)[0], *put));
  EXPECT_EQ((*list)[1].intervention_id(), "iv-2");
  EXPECT_EQ((*list)[1].edits(0).copy(), v1::CONCEPT_COPY_HISTORY);

  v1::Override ov;
  ov.set_decision_id("d-1");
  ov.set_skill("close(fridge)");
  ov.set_reason("door already open");
  ov.set_operator_id("bob");
  auto ovp = store_->PutOverride(ov);
  ASSERT_OK(ovp);
  auto ovs = store_->ListOverrides("d-1");
  ASSERT_OK(ovs);
  ASSERT_EQ(ovs->size(), 1u);
  EXPECT_TRUE(MessageDifferencer::Equals((*ovs)[0], *ovp));

  iv.set_decision_id("d-404");
  auto orphan = store_->PutIntervention(iv);
  EXPECT_EQ(orphan.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(orphan.status().message(), HasSubstr("intervention.decision_id: decision 'd-404' does not exist"));
  ov.set_decision_id("d-404");
  EXPECT_EQ(store_->PutOverride(ov).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store_->ListInterventions("d-404").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->PutIntervention(second).status().code(), absl::StatusCode::kAlreadyExists);
  iv.set_decision_id("d-1");
  iv.clear_edits();
  EXPECT_THAT(store_->PutIntervention(iv).status().message(), HasSubstr("intervention.edits is empty"));
}

TEST_P(StoreTest, CounterfactualsAreKeptWithTheirDecision) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  v1::Counterfactual cf;
  cf.set_decision_id("d-1");
  cf.set_skill("close(fridge)");
  auto* e = cf.add_edits();
  e->set_concept_name("door_open");
  e->set_value(0.61);
  e->set_before(0.4);
  cf.set_total_change(0.21);
  *cf.mutable_path()->add_steps() = Step(0, "door_open", 0.5, 0.61);
  cf.mutable_path()->set_leaf(2);
  cf.set_model_version("m1");
  auto put = store_->PutCounterfactual(cf);
  ASSERT_OK(put);
  EXPECT_FALSE(put->counterfactual_id().empty());
  EXPECT_TRUE(put->has_time());
  EXPECT_EQ(put->edits(0).copy(), v1::CONCEPT_COPY_CURRENT);  // the default copy
  v1::Counterfactual none = cf;                                 // "already chosen": no edits
  none.set_skill("open(fridge)");
  none.clear_edits();
  none.set_total_change(0);
  ASSERT_OK(store_->PutCounterfactual(none));
  EXPECT_FALSE(store_->GetDecision("d-1")->intervened());  // a counterfactual is not an intervention

  auto list = store_->ListCounterfactuals("d-1");
  ASSERT_OK(list);
  ASSERT_EQ(list->size(), 2u);
  EXPECT_TRUE(MessageDifferencer::Equals((*list)[0], *put));
  EXPECT_EQ((*list)[1].skill(), "open(fridge)");

  EXPECT_EQ(store_->PutCounterfactual(*put).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->ListCounterfactuals("d-404").status().code(), absl::StatusCode::kNotFound);
  v1::Counterfactual bad = cf;
  bad.set_decision_id("d-404");
  EXPECT_EQ(store_->PutCounterfactual(bad).status().code(), absl::StatusCode::kFailedPrecondition);
  bad = cf;
  bad.mutable_edits(0)->set_before(std::numeric_limits<double>::quiet_NaN());
  EXPECT_THAT(store_->PutCounterfactual(bad).status().message(), HasSubstr("counterfactual.edits[0]: a value is not finite"));
  bad = cf;
  bad.set_total_change(-1);
  EXPECT_EQ(store_->PutCounterfactual(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = cf;
  bad.clear_skill();
  EXPECT_THAT(store_->PutCounterfactual(bad).status().message(), HasSubstr("counterfactual.skill is empty"));
  EXPECT_EQ(store_->ListCounterfactuals("d-1")->size(), 2u);  // nothing half-written
}

// ----------------------------------------------------------------------------------------
// Audit

TEST_P(StoreTest, AuditFiltersEachField) {
  AddModel("m1");
  AddModel("m2");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  // d1..d6 at increasing times.
  std::vector<v1::Decision> ds = {
      MakeDecision("d1", 100, "open(fridge)", "open(fridge)"),
      MakeDecision("d2", 200, "move(mango, fridge)", "close(fridge)"),
      MakeDecision("d3", 300, "close(fridge)", ""),
      MakeDecision("d4", 400, "open(fridge)", "move(mango, fridge)"),
      MakeDecision("d5", 500, "open(fridge)", ""),
      MakeDecision("d6", 600, "close(fridge)", "close(fridge)"),
  };
  ds[0].set_episode_id("ep-1");
  ds[1].set_episode_id("ep-1");
  ds[2].set_episode_id("ep-2");
  ds[3].set_robot_id("panda-2");
  ds[4].set_model_version("m2");
  *ds[5].mutable_path()->add_steps() = Step(4, "mango_in_fridge", 0.5, 0.7, v1::CONCEPT_COPY_HISTORY);
  ds[1].mutable_path()->mutable_steps(0)->set_concept_name("mango_in_hand");
  for (const auto& d : ds) ASSERT_OK(store_->PutDecision(d));
  v1::Intervention iv;
  iv.set_decision_id("d3");
  iv.add_edits()->set_concept_name("door_open");
  ASSERT_OK(store_->PutIntervention(iv));

  using Intervened = store::AuditQuery::Intervened;
  const auto ns = [](int64_t seconds) { return seconds * 1000000000; };
  auto ids = [&](auto&& setup) {
    store::AuditQuery q;
    setup(q);
    return Ids(AuditAll(q));
  };
  EXPECT_THAT(ids([](auto&) {}), ElementsAre("d1", "d2", "d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.episode_id = "ep-1"; }), ElementsAre("d1", "d2"));
  EXPECT_THAT(ids([](auto& q) { q.robot_id = "panda-2"; }), ElementsAre("d4"));
  EXPECT_THAT(ids([&](auto& q) { q.since_ns = ns(300); }), ElementsAre("d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([&](auto& q) { q.until_ns = ns(300); }), ElementsAre("d1", "d2"));
  EXPECT_THAT(ids([&](auto& q) {
                q.since_ns = ns(200);
                q.until_ns = ns(400);
              }),
              ElementsAre("d2", "d3"));
  EXPECT_THAT(ids([](auto& q) { q.model_version = "m2"; }), ElementsAre("d5"));
  EXPECT_THAT(ids([](auto& q) { q.predicted_skill = "open(fridge)"; }), ElementsAre("d1", "d4", "d5"));
  EXPECT_THAT(ids([](auto& q) { q.expected_skill = "close(fridge)"; }), ElementsAre("d2", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.mismatch_only = true; }), ElementsAre("d2", "d4"));
  EXPECT_THAT(ids([](auto& q) { q.concept_on_path = "mango_in_fridge"; }), ElementsAre("d6"));
  EXPECT_THAT(ids([](auto& q) { q.concept_on_path = "mango_in_hand"; }), ElementsAre("d2"));
  EXPECT_THAT(ids([](auto& q) { q.concept_on_path = "door_open"; }), ElementsAre("d1", "d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.intervened = Intervened::kYes; }), ElementsAre("d3"));
  EXPECT_THAT(ids([](auto& q) { q.intervened = Intervened::kNo; }), ElementsAre("d1", "d2", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) {
                q.predicted_skill = "open(fridge)";
                q.mismatch_only = true;
                q.robot_id = "panda-2";
              }),
              ElementsAre("d4"));
  EXPECT_TRUE(ids([](auto& q) { q.episode_id = "nope"; }).empty());

  // Audited decisions carry their full content.
  auto got = AuditAll({.intervened = Intervened::kYes});
  ASSERT_EQ(got.size(), 1u);
  v1::Decision want = ds[2];
  want.set_intervened(true);
  want.set_path_confidence(model::PathConfidence(want.path()));  // derived from the stored path
  EXPECT_TRUE(MessageDifferencer::Equals(got[0], want)) << got[0].DebugString();

  auto noop = [](const store::AuditPage&) { return absl::OkStatus(); };
  EXPECT_THAT(store_->Audit({.page_size = -1}, noop).message(), HasSubstr("audit.page_size"));
  EXPECT_THAT(store_->Audit({.limit = -1}, noop).message(), HasSubstr("audit.limit"));
  const absl::Status reversed = store_->Audit({.since_ns = ns(500), .until_ns = ns(100)}, noop);
  EXPECT_EQ(reversed.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(reversed.message(), HasSubstr("audit.since is after audit.until"));
}

TEST_P(StoreTest, AuditPagesByTimeThenIdWithALimit) {
  AddModel("m1");
  // 25 decisions; pairs share a timestamp so the id breaks ties.
  for (int i = 24; i >= 0; --i) {
    ASSERT_OK(store_->PutDecision(MakeDecision(std::string("d") + static_cast<char>('a' + i), 1000 + i / 2, "open(fridge)")));
  }
  std::vector<std::string> want;
  for (int i = 0; i < 25; ++i) want.push_back(std::string("d") + static_cast<char>('a' + i));

  store::AuditQuery q{.page_size = 10};
  std::vector<int> sizes;
  EXPECT_EQ(Ids(AuditAll(q, &sizes)), want);
  EXPECT_THAT(sizes, ElementsAre(10, 10, 5));

  q.page_size = 5;
  sizes.clear();
  EXPECT_EQ(Ids(AuditAll(q, &sizes)), want);
  EXPECT_THAT(sizes, ElementsAre(5, 5, 5, 5, 5));  // the fifth page knows it is the last

  q.limit = 12;
  sizes.clear();
  auto limited = Ids(AuditAll(q, &sizes));
  EXPECT_EQ(limited, std::vector<std::string>(want.begin(), want.begin() + 12));
  EXPECT_THAT(sizes, ElementsAre(5, 5, 2));

  q.limit = 0;
  q.page_size = 5000;  // capped at 1000
  sizes.clear();
  AuditAll(q, &sizes);
  EXPECT_THAT(sizes, ElementsAre(25));

  sizes.clear();
  EXPECT_TRUE(AuditAll({.model_version = "nope"}, &sizes).empty());
  EXPECT_THAT(sizes, ElementsAre(0));  // one empty, last page

  // Stopping from the callback.
  int pages = 0;
  q.page_size = 5;
  EXPECT_EQ(store_->Audit(q,
                          [&](const store::AuditPage&) {
                            ++pages;
                            return absl::CancelledError("client went away");
                          })
                .code(),
            absl::StatusCode::kCancelled);
  EXPECT_EQ(pages, 1);
}

// Group commit: decisions from many threads share commits, and one refused decision in a batch
// takes nothing else with it.
TEST_P(StoreTest, ConcurrentDecisionsShareCommitsAndARefusedOneTakesNothingWithIt) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("taken", 1700000000, "open(fridge)")));
  constexpr int kThreads = 8, kEach = 25;
  const int64_t start = store_->FullSyncCommits();
  std::atomic<int> stored{0}, refused{0}, wrong{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kEach; ++i) {
        const bool duplicate = i % 5 == 4;  // every fifth one reuses an id that is taken
        auto d = MakeDecision(duplicate ? "taken" : absl::StrCat("d-", t, "-", i), 1700000001 + i, "open(fridge)");
        auto put = store_->PutDecision(d);
        if (put.ok() && !duplicate) {
          ++stored;
        } else if (!put.ok() && duplicate && put.status().code() == absl::StatusCode::kAlreadyExists &&
                   absl::StrContains(put.status().message(), "decision 'taken' already exists")) {
          ++refused;
        } else {
          ++wrong;
        }
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(stored.load(), kThreads * kEach * 4 / 5);
  EXPECT_EQ(refused.load(), kThreads * kEach / 5);
  for (int t = 0; t < kThreads; ++t) {
    for (int i = 0; i < kEach; ++i) {
      if (i % 5 == 4) continue;
      EXPECT_TRUE(store_->GetDecision(absl::StrCat("d-", t, "-", i)).ok()) << t << " " << i;
    }
  }
  const int64_t commits = store_->FullSyncCommits() - start;
  EXPECT_LE(commits, kThreads * kEach) << "never more than one commit per write";
  EXPECT_GE(commits, 1);
  ::testing::Test::RecordProperty("durable_commits_for_200_decisions", static_cast<int>(commits));
}

}  // namespace
}  // namespace concepttree::store
