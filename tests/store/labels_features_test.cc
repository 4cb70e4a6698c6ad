// Store tests: labels and the feature cache, with their library types FeatureKey,
// FrameFeatureVector and FeatureLookup (common/store/labels_features.cc).
#include <limits>
#include <string>
#include <vector>

#include "common/store/store.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::StoreTest;

// ----------------------------------------------------------------------------------------
// Labels

TEST_P(StoreTest, LabelsAreStoredReplacedAndListed) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const int64_t f1 = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1))->frame_id();
  const int64_t other = store_->PutFrame(MakeFrame("ep-2", 0, 0, 0))->frame_id();

  std::vector<v1::Label> req;
  auto add = [&](int64_t frame, const std::string& concept_name, int value, const std::string& annotator) {
    v1::Label* l = &req.emplace_back();
    l->set_frame_id(frame);
    l->set_concept_name(concept_name);
    l->set_value(value);
    l->set_annotator(annotator);
    l->set_model("gpt-x");
    l->set_prompt_version("a2");
    l->set_raw_reply("{\"door_open\": 1}");
    l->set_copied_from_window_start(frame == f1);
  };
  add(f1, "door_open", 1, "sim-vlm");
  add(f0, "mango_in_hand", 0, "sim-vlm");
  add(f0, "door_open", 1, "sim-vlm");
  add(f0, "door_open", 0, "human");
  add(other, "door_open", 1, "sim-vlm");
  auto n = store_->PutLabels(req);
  ASSERT_OK(n);
  EXPECT_EQ(*n, 5);

  auto all = store_->ListLabels("ep-1", "");
  ASSERT_OK(all);
  ASSERT_EQ(all->size(), 4u);
  EXPECT_EQ((*all)[0].frame_id(), f0);
  EXPECT_EQ((*all)[0].concept_name(), "door_open");
  EXPECT_EQ((*all)[0].annotator(), "human");
  EXPECT_EQ((*all)[2].concept_name(), "mango_in_hand");
  EXPECT_EQ((*all)[3].frame_id(), f1);
  EXPECT_TRUE((*all)[3].copied_from_window_start());
  EXPECT_EQ((*all)[3].raw_reply(), "{\"door_open\": 1}");
  EXPECT_EQ(store_->ListLabels("ep-1", "human")->size(), 1u);

  // Same key again replaces the value.
  std::vector<v1::Label> again = {(*all)[0]};
  again[0].set_value(1);
  ASSERT_OK(store_->PutLabels(again));
  auto human = store_->ListLabels("ep-1", "human");
  ASSERT_EQ(human->size(), 1u);
  EXPECT_EQ((*human)[0].value(), 1);

  std::vector<v1::Label> bad = {(*all)[0], (*all)[0]};
  bad[1].set_value(2);
  auto s = store_->PutLabels(bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("labels[1].value"));
  bad[1].set_value(0);
  bad[1].set_frame_id(999);
  s = store_->PutLabels(bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.status().message(), HasSubstr("frame 999"));
  // All or nothing: the valid first label of the failed batch was not applied either.
  EXPECT_EQ((*store_->ListLabels("ep-1", "human"))[0].value(), 1);
  EXPECT_EQ(store_->ListLabels("nope", "").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, LabelValidationNamesTheElementAndField) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  v1::Label good;
  good.set_frame_id(f0);
  good.set_concept_name("door_open");
  good.set_value(1);
  good.set_annotator("human");

  auto expect_invalid = [&](const std::vector<v1::Label>& labels, const std::string& field) {
    auto s = store_->PutLabels(labels);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_THAT(s.status().message(), HasSubstr(field));
  };
  v1::Label bad = good;
  bad.set_frame_id(0);
  expect_invalid({bad}, "labels[0].frame_id must be > 0");
  bad = good;
  bad.clear_concept_name();
  expect_invalid({good, bad}, "labels[1].concept_name is empty");
  bad = good;
  bad.clear_annotator();
  expect_invalid({good, good, bad}, "labels[2].annotator is empty");
  EXPECT_TRUE(store_->ListLabels("ep-1", "")->empty()) << "a refused batch stores nothing";

  auto none = store_->PutLabels({});
  ASSERT_OK(none);
  EXPECT_EQ(*none, 0);
  auto one = store_->PutLabels({good});
  ASSERT_OK(one);
  EXPECT_EQ(*one, 1);
}

// ----------------------------------------------------------------------------------------
// Feature cache

TEST_P(StoreTest, FeatureCacheHitsAndMisses) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const int64_t f1 = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1))->frame_id();
  FeatureKey encoder{.encoder_id = "classic", .encoder_version = "1"};
  std::vector<FrameFeatureVector> put = {{.frame_id = f0, .values = {0.5f, -1.25f, 3.0e-8f}}};
  auto n = store_->PutFeatures(encoder, put);
  ASSERT_OK(n);
  EXPECT_EQ(*n, 1);

  const std::vector<int64_t> get = {f1, f0};
  auto got = store_->GetFeatures(encoder, get);
  ASSERT_OK(got);
  ASSERT_EQ(got->found.size(), 1u);
  EXPECT_EQ(got->found[0], put[0]);  // bit for bit
  EXPECT_THAT(got->missing_frame_ids, ElementsAre(f1));
  FeatureKey v2 = encoder;
  v2.encoder_version = "2";
  EXPECT_EQ(store_->GetFeatures(v2, get)->missing_frame_ids.size(), 2u);

  // Same encoder version, different dimension: refused.
  put[0].values.push_back(1.0f);
  put[0].frame_id = f1;
  auto dim = store_->PutFeatures(encoder, put);
  EXPECT_EQ(dim.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(dim.status().message(), HasSubstr("dimension 3"));
  put[0].frame_id = 777;
  EXPECT_EQ(store_->PutFeatures(v2, put).status().code(), absl::StatusCode::kFailedPrecondition);
  v2.encoder_id = "";
  EXPECT_THAT(store_->PutFeatures(v2, put).status().message(), HasSubstr("encoder_id"));
}

TEST_P(StoreTest, FeatureArgumentsAreValidatedAndNameTheField) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const FeatureKey encoder{.encoder_id = "classic", .encoder_version = "1"};
  const FrameFeatureVector good{.frame_id = f0, .values = {0.5f, 1.5f}};

  auto expect_invalid = [&](const absl::Status& s, const std::string& field) {
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_THAT(s.message(), HasSubstr(field));
  };
  expect_invalid(store_->PutFeatures({.encoder_version = "1"}, {good}).status(), "put_features.encoder_id is empty");
  expect_invalid(store_->PutFeatures({.encoder_id = "classic"}, {good}).status(),
                 "put_features.encoder_version is empty");
  expect_invalid(store_->GetFeatures({.encoder_version = "1"}, {f0}).status(), "get_features.encoder_id is empty");
  expect_invalid(store_->GetFeatures({.encoder_id = "classic"}, {f0}).status(),
                 "get_features.encoder_version is empty");
  expect_invalid(ValidateFeatureKey({}, "put_features"), "put_features.encoder_id");

  FrameFeatureVector bad = good;
  bad.frame_id = 0;
  expect_invalid(store_->PutFeatures(encoder, {bad}).status(), "features[0].frame_id must be > 0");
  bad = good;
  bad.values.clear();
  expect_invalid(store_->PutFeatures(encoder, {good, bad}).status(), "features[1].values is empty");
  bad = good;
  bad.values[1] = std::numeric_limits<float>::quiet_NaN();
  expect_invalid(store_->PutFeatures(encoder, {bad}).status(), "features[0].values holds a non-finite value");
  bad.values[1] = std::numeric_limits<float>::infinity();
  expect_invalid(ValidateFeatureVectors({bad}), "features[0].values holds a non-finite value");
  bad = good;
  bad.values.push_back(2.5f);
  expect_invalid(store_->PutFeatures(encoder, {good, bad}).status(),
                 "features[1] has 3 values but features[0] has 2");
  EXPECT_THAT(store_->GetFeatures(encoder, {f0})->missing_frame_ids, ElementsAre(f0)) << "nothing stored";

  auto none = store_->PutFeatures(encoder, {});
  ASSERT_OK(none);
  EXPECT_EQ(*none, 0);
  ASSERT_OK(ValidateFeatureVectors({}));
  auto empty_lookup = store_->GetFeatures(encoder, {});
  ASSERT_OK(empty_lookup);
  EXPECT_EQ(*empty_lookup, FeatureLookup{});
}

TEST_P(StoreTest, FeatureBatchesAreAllOrNothingAndReplaceByKey) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const int64_t f1 = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1))->frame_id();
  const FeatureKey encoder{.encoder_id = "classic", .encoder_version = "1"};

  // The second vector names a missing frame: the first is not stored either.
  auto s = store_->PutFeatures(encoder, {{.frame_id = f0, .values = {1.0f}}, {.frame_id = 999, .values = {2.0f}}});
  EXPECT_EQ(s.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.status().message(), HasSubstr("features[1].frame_id: frame 999 does not exist"));
  EXPECT_THAT(store_->GetFeatures(encoder, {f0})->missing_frame_ids, ElementsAre(f0));

  // Storing a key again replaces its vector; found vectors come in request order.
  ASSERT_OK(store_->PutFeatures(encoder, {{.frame_id = f0, .values = {1.0f}}, {.frame_id = f1, .values = {2.0f}}}));
  ASSERT_OK(store_->PutFeatures(encoder, {{.frame_id = f0, .values = {-3.0f}}}));
  auto got = store_->GetFeatures(encoder, {f1, 12345, f0});
  ASSERT_OK(got);
  const FeatureLookup want{.found = {{.frame_id = f1, .values = {2.0f}}, {.frame_id = f0, .values = {-3.0f}}},
                           .missing_frame_ids = {12345}};
  EXPECT_EQ(*got, want);
}

}  // namespace
}  // namespace concepttree::store
