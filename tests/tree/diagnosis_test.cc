// Diagnosis suggests edits that reach the nearest correct leaf (issue 14, item 1): the
// divergent concept goes inside the interval the whole target path allows it, not just to
// the other side of one threshold; when other concepts on that path are on the wrong side
// too, the diagnosis says no single edit reaches it and lists them. Applying the edits
// always gives the expected skill, checked over many fitted trees and rows.
#include <random>

#include "common/tree/diagnosis.h"
#include "common/tree/tree_learner.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::tree {
namespace {

// A hand-made tree over concepts c0, c1 (node ids in sklearn's pre-order):
//   0: c0 <= 0.5 ? 1 : 4
//   1: c0 <= 0.2 ? leaf 2 "a" : leaf 3 "b"      (c0 tested twice on the way to "b")
//   4: c1 <= 0.5 ? leaf 5 "a" : leaf 6 "c"
TreeModel TwiceTested() {
  TreeModel m;
  m.classes = {"a", "b", "c"};
  m.feature_names = {"c0", "c1"};
  m.children_left = {1, 2, kLeaf, kLeaf, 5, kLeaf, kLeaf};
  m.children_right = {4, 3, kLeaf, kLeaf, 6, kLeaf, kLeaf};
  m.feature = {0, 0, kUndefinedFeature, kUndefinedFeature, 1, kUndefinedFeature, kUndefinedFeature};
  m.threshold = {0.5, 0.2, -2, -2, 0.5, -2, -2};
  m.impurity.assign(7, 0.0);
  m.n_node_samples.assign(7, 1);
  m.weighted_n_node_samples.assign(7, 1.0);
  const int leaf_class[] = {0, 0, 0, 1, 0, 0, 2};
  m.value.assign(7 * 3, 0.0);
  for (int n = 0; n < 7; ++n) m.value[n * 3 + leaf_class[n]] = 1.0;
  return m;
}

TEST(Diagnosis, TheEditLandsInsideEveryConstraintOfTheCorrectPath) {
  const TreeModel m = TwiceTested();
  ASSERT_TRUE(m.Validate().ok()) << m.Validate();
  // c0 = 0.9 goes right at the root and ends at leaf 5 "a"; the operator expected "b", whose
  // path needs 0.2 < c0 <= 0.5. Setting c0 to 0 (the other side of the root's threshold)
  // would land on leaf 2 "a" again.
  const std::vector<double> x = {0.9, 0.1};
  ASSERT_EQ(m.classes[m.Predict(x)], "a");
  auto d = Diagnose(m, x, "b", /*history=*/false, 2);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->divergent_node, 0);
  EXPECT_EQ(d->target_leaf, 3);
  EXPECT_EQ(d->required, Branch::kLeft);
  EXPECT_DOUBLE_EQ(d->lower, 0.2);
  EXPECT_DOUBLE_EQ(d->upper, 0.5);
  EXPECT_DOUBLE_EQ(d->suggested_value, 0.35);
  EXPECT_TRUE(d->single_edit);
  ASSERT_EQ(d->edits.size(), 1u);
  auto iv = Intervene(m, x, d->edits);
  ASSERT_TRUE(iv.ok());
  EXPECT_EQ(iv->after.leaf, 3);
  EXPECT_EQ(m.classes[iv->after.predicted_class], "b");
  EXPECT_EQ(m.classes[m.Predict(std::vector<double>{0.0, 0.1})], "a");  // the old 0/1 suggestion
}

TEST(Diagnosis, SaysWhenNoSingleConceptEditReachesThePath) {
  const TreeModel m = TwiceTested();
  // c0 = 0.1, c1 = 0.1 ends at leaf 2 "a"; "c" needs c0 > 0.5 and c1 > 0.5.
  const std::vector<double> x = {0.1, 0.1};
  auto d = Diagnose(m, x, "c", false, 2);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->target_leaf, 6);
  EXPECT_EQ(d->feature, 0);
  EXPECT_FALSE(d->single_edit);
  ASSERT_EQ(d->edits.size(), 2u);
  EXPECT_EQ(d->edits[0].feature, 0);  // the divergent concept first
  EXPECT_EQ(d->edits[0].value, 1.0);
  EXPECT_EQ(d->edits[1].feature, 1);
  EXPECT_EQ(d->edits[1].value, 1.0);
  EXPECT_TRUE(std::isinf(d->upper));
  auto iv = Intervene(m, x, d->edits);
  ASSERT_TRUE(iv.ok());
  EXPECT_EQ(m.classes[iv->after.predicted_class], "c");
}

// Fix rate 100 % by construction: over trees fitted to random data (where thresholds are
// far from 0 and 1 and concepts recur along paths), every diagnosable wrong decision's
// edits reach the target leaf and the expected skill; the suggested value lies inside the
// reported interval; single_edit says whether one edit sufficed.
TEST(Diagnosis, TheSuggestedEditsFixEveryDiagnosableWrongDecision) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int diagnosed = 0, single = 0, not_reachable = 0;
  for (int t = 0; t < 20; ++t) {
    TrainingSet data;
    const int f = 3 + t % 4;
    for (int k = 0; k < f; ++k) data.feature_names.push_back("c" + std::to_string(k));
    for (int r = 0; r < 200; ++r) {
      double s = 0;
      for (int k = 0; k < f; ++k) {
        const double v = u(rng);
        data.values.push_back(v);
        s += v * (k + 1);
      }
      data.labels.push_back(std::string(1, static_cast<char>('a' + static_cast<int>(s * 3) % 5)));
    }
    TreeOptions opt;
    opt.max_depth = 4 + t % 4;
    opt.random_state = static_cast<uint32_t>(t);
    auto m = FitDecisionTree(data, opt);
    ASSERT_TRUE(m.ok()) << m.status();
    for (int r = 0; r < 50; ++r) {
      std::vector<double> x(f);
      for (double& v : x) v = u(rng);
      for (const std::string& expected : m->classes) {
        if (m->classes[m->Predict(x)] == expected) continue;
        auto d = Diagnose(*m, x, expected, false, f);
        if (!d.ok()) {
          ASSERT_EQ(d.status().code(), absl::StatusCode::kNotFound) << d.status();
          ++not_reachable;
          continue;
        }
        ++diagnosed;
        single += d->single_edit;
        ASSERT_FALSE(d->edits.empty());
        EXPECT_EQ(d->edits[0].feature, d->feature);
        EXPECT_EQ(d->single_edit, d->edits.size() == 1);
        EXPECT_GT(d->suggested_value, d->lower);
        EXPECT_LE(d->suggested_value, d->upper);
        auto iv = Intervene(*m, x, d->edits);
        ASSERT_TRUE(iv.ok());
        ASSERT_EQ(iv->after.leaf, d->target_leaf);
        ASSERT_EQ(m->classes[iv->after.predicted_class], expected);
      }
    }
  }
  EXPECT_GT(diagnosed, 1000);
  EXPECT_GT(single, 0);
  EXPECT_LT(single, diagnosed);  // some need more than the divergent concept
  std::printf("diagnosed %d wrong decisions: all fixed by their edits, %d (%.1f %%) by one concept; %d not reachable\n",
              diagnosed, single, 100.0 * single / diagnosed, not_reachable);
}

}  // namespace
}  // namespace concepttree::tree
