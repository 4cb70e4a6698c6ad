#include <cmath>
#include <vector>

#include "common/metrics/episode_metrics.h"
#include "common/metrics/interpretability.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::metrics {
namespace {

using ::testing::DoubleNear;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(CompletionRateTest, LongestCorrectPrefixOverT) {
  // T = 7 (Heat-Bread). Wrong at step 4 (1-based): prefix 3 → 3/7, even though
  // steps 5..7 are right again (ground truth was executed after the error).
  EXPECT_DOUBLE_EQ(*CompletionRate({0, 3, 1, 2, 0, 4, 1}, {0, 3, 1, 1, 0, 4, 1}), 3.0 / 7.0);
  EXPECT_EQ(*CorrectPrefixLength({0, 3, 1, 2, 0, 4, 1}, {0, 3, 1, 1, 0, 4, 1}), 3);
  EXPECT_DOUBLE_EQ(*CompletionRate({1, 2, 3}, {1, 2, 3}), 1.0);
  EXPECT_DOUBLE_EQ(*CompletionRate({9, 2, 3}, {1, 2, 3}), 0.0);
  EXPECT_DOUBLE_EQ(*CompletionRate({1, 2, 9}, {1, 2, 3}), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(*CompletionRate(EpisodeResult{{5}, {5}}), 1.0);
}

TEST(CompletionRateTest, MeanOverEpisodesAndStepAccuracy) {
  std::vector<EpisodeResult> eps = {
      {{0, 1, 2, 3}, {0, 1, 2, 3}},  // CR 1, 4/4 right
      {{0, 9, 2, 3}, {0, 1, 2, 3}},  // CR 1/4, 3/4 right
      {{9, 1}, {0, 1}},              // CR 0, 1/2 right
  };
  EXPECT_DOUBLE_EQ(*MeanCompletionRate(eps), (1.0 + 0.25 + 0.0) / 3.0);
  EXPECT_DOUBLE_EQ(*StepAccuracy(eps[1].predicted, eps[1].expected), 0.75);
  EXPECT_DOUBLE_EQ(*PooledStepAccuracy(eps), 8.0 / 10.0);
  auto by_step = AccuracyByStep(eps);
  ASSERT_TRUE(by_step.ok());
  EXPECT_THAT(*by_step, ElementsAre(DoubleNear(2.0 / 3, 1e-15), DoubleNear(2.0 / 3, 1e-15),
                                    DoubleNear(1.0, 1e-15), DoubleNear(1.0, 1e-15)));
}

TEST(CompletionRateTest, BadInputs) {
  auto a = CompletionRate({1, 2}, {1, 2, 3});
  ASSERT_FALSE(a.ok());
  EXPECT_THAT(std::string(a.status().message()), HasSubstr("2 predictions for 3 expected"));
  EXPECT_FALSE(CompletionRate({}, {}).ok());
  EXPECT_FALSE(MeanCompletionRate({}).ok());
  auto b = MeanCompletionRate({{{1}, {1}}, {{1, 2}, {1}}});
  ASSERT_FALSE(b.ok());
  EXPECT_THAT(std::string(b.status().message()), HasSubstr("episode 1"));
}

TEST(MeanStdTest, PopulationByDefaultLikeThePaperTables) {
  // Paper Table (Fruits-Snacks UC): 5.40 ± 0.49 over 5 seeds = {5,5,5,6,6}.
  auto s = ComputeMeanStd({5, 5, 5, 6, 6});
  ASSERT_TRUE(s.ok());
  EXPECT_DOUBLE_EQ(s->mean, 5.4);
  EXPECT_NEAR(s->std, std::sqrt(0.24), 1e-15);  // 0.4899 → "0.49"
  EXPECT_EQ(s->n, 5);
  auto sample = ComputeMeanStd({5, 5, 5, 6, 6}, StdKind::kSample);
  ASSERT_TRUE(sample.ok());
  EXPECT_NEAR(sample->std, std::sqrt(0.3), 1e-15);  // 0.5477: not what the paper prints
  // Heat-Bread IN 12.60 ± 1.36 = {11,11,13,14,14} with population std.
  EXPECT_NEAR(ComputeMeanStd({11, 11, 13, 14, 14})->std, 1.3565, 1e-4);
  // Constant values (ConceptSLC 85.71 ± 0.00).
  EXPECT_DOUBLE_EQ(ComputeMeanStd({0.8571, 0.8571, 0.8571})->std, 0.0);
  EXPECT_FALSE(ComputeMeanStd({}).ok());
  EXPECT_FALSE(ComputeMeanStd({1.0}, StdKind::kSample).ok());
  EXPECT_FALSE(ComputeMeanStd({1.0, std::nan("")}).ok());
}

TEST(TreeStatsTest, HandComputed) {
  // 4 test steps in a tree with 6 internal nodes over 3 features.
  std::vector<PathSummary> paths = {{{2, 0, 1}}, {{2, 0}}, {{2, 0, 1}}, {{2, 1, 1, 0}}};
  auto s = ComputeTreeStats(paths, 6);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->used_concepts, 3);
  EXPECT_EQ(s->internal_nodes, 6);
  EXPECT_DOUBLE_EQ(s->mean_path_length, (3 + 2 + 3 + 4) / 4.0);
}

TEST(TreeStatsTest, HistoryFeaturesMapToTheirConcept) {
  // M = 4: features 1 and 5 are c_{t-1}[1] and c_t[1].
  std::vector<PathSummary> paths = {{{5, 1}}, {{5, 6}}, {{0}}};
  EXPECT_EQ(ComputeTreeStats(paths, 3)->used_concepts, 4);  // {0,1,5,6}
  auto mapped = ComputeTreeStats(paths, 3, ConceptMapping{4});
  ASSERT_TRUE(mapped.ok());
  EXPECT_EQ(mapped->used_concepts, 3);  // {0,1,2}
  EXPECT_DOUBLE_EQ(mapped->mean_path_length, 5.0 / 3.0);
}

TEST(TreeStatsTest, BadInputs) {
  EXPECT_FALSE(ComputeTreeStats({}, 3).ok());
  auto neg = ComputeTreeStats({{{-1}}}, 3);
  ASSERT_FALSE(neg.ok());
  EXPECT_THAT(std::string(neg.status().message()), HasSubstr("feature -1"));
  auto too_long = ComputeTreeStats({{{0, 1, 2}}}, 2);
  ASSERT_FALSE(too_long.ok());
  EXPECT_THAT(std::string(too_long.status().message()), HasSubstr("only 2"));
}

TEST(ConceptImportanceTest, NormalisedWithinPathThenAveraged) {
  // Step 1: {2,0,1}   → 1/3 each.
  // Step 2: {2,0}     → 1/2 for 2 and 0.
  // Step 3: {2,2,1,0} → 2: 1/2, 1: 1/4, 0: 1/4.
  // Average over 3 steps.
  std::vector<PathSummary> paths = {{{2, 0, 1}}, {{2, 0}}, {{2, 2, 1, 0}}};
  auto imp = ConceptImportance(paths, 4);
  ASSERT_TRUE(imp.ok()) << imp.status();
  EXPECT_THAT(*imp, ElementsAre(DoubleNear((1.0 / 3 + 0.5 + 0.25) / 3, 1e-15),
                                DoubleNear((1.0 / 3 + 0.0 + 0.25) / 3, 1e-15),
                                DoubleNear((1.0 / 3 + 0.5 + 0.5) / 3, 1e-15),
                                DoubleNear(0.0, 1e-15)));
  double total = 0;
  for (double v : *imp) total += v;
  EXPECT_NEAR(total, 1.0, 1e-15);
}

TEST(ConceptImportanceTest, HistoryMappingAndEmptyPaths) {
  // M = 2, features 0..3; step 2 is a root leaf (empty path).
  std::vector<PathSummary> paths = {{{3, 1}}, {{}}, {{0, 2}}};
  auto imp = ConceptImportance(paths, 4, ConceptMapping{2});
  ASSERT_TRUE(imp.ok()) << imp.status();
  EXPECT_THAT(*imp, ElementsAre(DoubleNear(1.0 / 3, 1e-15), DoubleNear(1.0 / 3, 1e-15)));
  EXPECT_FALSE(ConceptImportance(paths, 3, ConceptMapping{2}).ok());  // 3 % 2 != 0
  auto out_of_range = ConceptImportance({{{4}}}, 4);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_THAT(std::string(out_of_range.status().message()), HasSubstr("not in [0, 4)"));
  EXPECT_FALSE(ConceptImportance({}, 4).ok());
}

}  // namespace
}  // namespace concepttree::metrics
