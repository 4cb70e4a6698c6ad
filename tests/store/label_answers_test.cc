// Store tests: VLM label answers (common/store/label_answers.cc) — the window's labels written
// with the answer, one valid answer per window, the cache key, failures kept with their reason.
#include <string>
#include <vector>

#include "common/store/store.h"
#include "common/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::testing::HasSubstr;
using testing::StoreTest;

class LabelAnswers : public StoreTest {
 protected:
  void SetUp() override {
    StoreTest::SetUp();
    v1::ConceptSet set;
    set.set_task("fruits-snacks");
    set.add_concepts()->set_name("door_open");
    set.add_concepts()->set_name("mango_visible");
    ASSERT_OK(store_->PutConceptSet(set));
    ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
    for (int w = 0; w < 3; ++w) window1_.push_back(store_->PutFrame(MakeFrame("ep-1", w, 1, w))->frame_id());
    window0_ = store_->PutFrame(MakeFrame("ep-1", 10, 0, 0))->frame_id();
  }

  v1::LabelAnswer Answer(bool ok) {
    v1::LabelAnswer a;
    a.set_episode_id("ep-1");
    a.set_step(1);
    a.set_frame_id(window1_[0]);
    a.set_annotator("vlm");
    a.set_image_sha256(util::Sha256Hex("frame-ep-1-0"));
    a.set_concept_set_version(1);
    a.set_model("gpt-test");
    a.set_prompt_version("ct-label-v1");
    a.set_ok(ok);
    if (ok) {
      a.add_values(1);
      a.add_values(0);
    } else {
      a.set_failure("invalid answer: missing concept 'mango_visible'");
    }
    a.set_raw_reply(R"({"door_open": 1, "mango_visible": 0})");
    a.set_prompt_tokens(120);
    a.set_completion_tokens(20);
    a.set_latency_ms(350);
    a.set_requests(1);
    return a;
  }

  std::vector<int64_t> window1_;
  int64_t window0_ = 0;
};

TEST_P(LabelAnswers, AValidAnswerLabelsTheWholeWindow) {
  auto put = store_->PutLabelAnswer(Answer(true));
  ASSERT_OK(put);
  EXPECT_FALSE(put->answer_id().empty());
  auto labels = store_->ListLabels("ep-1", "vlm");
  ASSERT_OK(labels);
  ASSERT_EQ(labels->size(), 6u);  // 3 frames × 2 concepts; window 0 untouched
  for (const v1::Label& l : *labels) {
    EXPECT_NE(l.frame_id(), window0_);
    EXPECT_EQ(l.value(), l.concept_name() == "door_open" ? 1 : 0);
    EXPECT_EQ(l.model(), "gpt-test");
    EXPECT_EQ(l.prompt_version(), "ct-label-v1");
    const bool first = l.frame_id() == window1_[0];
    EXPECT_EQ(l.copied_from_window_start(), !first);
    EXPECT_EQ(l.raw_reply().empty(), !first);  // the reply is kept once, with the asked frame
  }
  auto listed = store_->ListLabelAnswers("ep-1", "vlm");
  ASSERT_OK(listed);
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_EQ((*listed)[0].prompt_tokens(), 120);
  EXPECT_EQ((*listed)[0].latency_ms(), 350);

  // One valid answer per window: the second is refused and changes nothing.
  EXPECT_EQ(store_->PutLabelAnswer(Answer(true)).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->ListLabelAnswers("ep-1", "")->size(), 1u);
}

TEST_P(LabelAnswers, AFailedAnswerIsKeptWithItsReasonAndLabelsNothing) {
  ASSERT_OK(store_->PutLabelAnswer(Answer(false)));
  ASSERT_OK(store_->PutLabelAnswer(Answer(false)));  // failures may repeat
  EXPECT_TRUE(store_->ListLabels("ep-1", "vlm")->empty());
  auto listed = store_->ListLabelAnswers("ep-1", "vlm");
  ASSERT_EQ(listed->size(), 2u);
  EXPECT_FALSE((*listed)[0].ok());
  EXPECT_THAT((*listed)[0].failure(), HasSubstr("missing concept"));
  ASSERT_OK(store_->PutLabelAnswer(Answer(true)));  // a later valid answer still lands
  EXPECT_EQ(store_->ListLabels("ep-1", "vlm")->size(), 6u);
}

TEST_P(LabelAnswers, TheCacheFindsAValidAnswerByItsKey) {
  const LabelAnswerKey key{.task = "fruits-snacks",
                           .image_sha256 = util::Sha256Hex("frame-ep-1-0"),
                           .concept_set_version = 1,
                           .model = "gpt-test",
                           .prompt_version = "ct-label-v1"};
  EXPECT_FALSE(store_->FindLabelAnswer(key)->has_value());
  ASSERT_OK(store_->PutLabelAnswer(Answer(false)));
  EXPECT_FALSE(store_->FindLabelAnswer(key)->has_value());  // failures are not answers
  ASSERT_OK(store_->PutLabelAnswer(Answer(true)));
  auto found = store_->FindLabelAnswer(key);
  ASSERT_OK(found);
  ASSERT_TRUE(found->has_value());
  EXPECT_THAT((*found)->values(), ::testing::ElementsAre(1, 0));
  for (auto change : std::vector<std::function<void(LabelAnswerKey&)>>{
           [](LabelAnswerKey& k) { k.model = "other"; }, [](LabelAnswerKey& k) { k.prompt_version = "v2"; },
           [](LabelAnswerKey& k) { k.concept_set_version = 2; }, [](LabelAnswerKey& k) { k.task = "cola"; }}) {
    LabelAnswerKey k = key;
    change(k);
    EXPECT_FALSE(store_->FindLabelAnswer(k)->has_value());
  }
  EXPECT_EQ(store_->FindLabelAnswer({}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(LabelAnswers, BadAnswersAreRefusedByName) {
  const auto refused = [&](const std::function<void(v1::LabelAnswer&)>& change) {
    v1::LabelAnswer a = Answer(true);
    change(a);
    absl::StatusOr<v1::LabelAnswer> r = store_->PutLabelAnswer(a);
    EXPECT_FALSE(r.ok());
    return std::string(r.status().message());
  };
  EXPECT_THAT(refused([](auto& a) { a.set_episode_id("ep-404"); }), HasSubstr("episode 'ep-404' does not exist"));
  EXPECT_THAT(refused([](auto& a) { a.set_concept_set_version(7); }), HasSubstr("version 7 not found"));
  EXPECT_THAT(refused([](auto& a) { a.add_values(1); }), HasSubstr("has 3 values; concept set"));
  EXPECT_THAT(refused([](auto& a) { a.set_values(0, 2); }), HasSubstr("values[0] must be 0 or 1, got 2"));
  EXPECT_THAT(refused([](auto& a) { a.set_step(5); }), HasSubstr("has no frames in window 5"));
  EXPECT_THAT(refused([&](auto& a) { a.set_frame_id(window1_[1]); }), HasSubstr("is not the first frame of window 1"));
  EXPECT_THAT(refused([](auto& a) { a.set_failure("x"); }), HasSubstr("failure is set on a valid answer"));
  EXPECT_THAT(refused([](auto& a) { a.set_ok(false); a.clear_values(); }), HasSubstr("failure is empty"));
  EXPECT_THAT(refused([](auto& a) { a.set_image_sha256("abc"); }), HasSubstr("64 hex digits"));
  EXPECT_THAT(refused([](auto& a) { a.set_latency_ms(-1); }), HasSubstr("must be finite and >= 0"));
  EXPECT_THAT(refused([](auto& a) { a.set_raw_reply(std::string(70000, 'x')); }), HasSubstr("raw_reply is 70000 bytes"));
  EXPECT_TRUE(store_->ListLabels("ep-1", "")->empty());  // nothing half-stored
  EXPECT_TRUE(store_->ListLabelAnswers("ep-1", "")->empty());
  EXPECT_EQ(store_->ListLabelAnswers("ep-404", "").status().code(), absl::StatusCode::kNotFound);
}

INSTANTIATE_TEST_SUITE_P(MemoryAndFile, LabelAnswers, ::testing::Bool());

}  // namespace
}  // namespace concepttree::store
