#include <cmath>

#include "common/tree/diagnosis.h"
#include "common/tree/export.h"
#include "common/tree/history.h"
#include "common/tree/tree_learner.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace concepttree::tree {
namespace {

using ::testing::HasSubstr;

TEST(SplitterSeed, MatchesNumpyRandomStateVectors) {
  // RandomState(s).randint(0, 0x7FFFFFFF), from ../shared/REFERENCES.md.
  EXPECT_EQ(SklearnSplitterSeed(0), 209652396u);
  EXPECT_EQ(SklearnSplitterSeed(1), 1791095845u);
  EXPECT_EQ(SklearnSplitterSeed(3), 218175338u);
  EXPECT_EQ(SklearnSplitterSeed(17), 1265576559u);
  EXPECT_EQ(SklearnSplitterSeed(42), 1608637542u);
  EXPECT_EQ(SklearnSplitterSeed(12345), 1845187042u);
}

// Two concepts; skill "a" when door_open <= 0.5 and "b"/"c" split by fruit_inside.
TrainingSet ToyData() {
  TrainingSet t;
  t.feature_names = {"door_open", "fruit_inside"};
  const double rows[][2] = {{0.1, 0.2}, {0.2, 0.9}, {0.15, 0.1}, {0.9, 0.1}, {0.8, 0.2}, {0.95, 0.9}, {0.85, 0.8}};
  const char* labels[] = {"a", "a", "a", "b", "b", "c", "c"};
  for (int i = 0; i < 7; ++i) {
    t.values.push_back(rows[i][0]);
    t.values.push_back(rows[i][1]);
    t.labels.push_back(labels[i]);
  }
  return t;
}

TEST(Fit, ToyTreeSeparatesAndExplains) {
  auto m = FitDecisionTree(ToyData(), {});
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_leaves(), 3);
  EXPECT_EQ(m->max_depth(), 2);
  const std::vector<double> x = {0.9, 0.85};
  EXPECT_EQ(m->classes[m->Predict(x)], "c");
  DecisionPath p = m->Path(x);
  ASSERT_EQ(p.steps.size(), 2u);
  EXPECT_EQ(p.steps[0].feature_name, "door_open");
  EXPECT_EQ(p.steps[0].branch, Branch::kRight);
  EXPECT_EQ(p.steps[1].feature_name, "fruit_inside");
  EXPECT_EQ(p.steps[1].branch, Branch::kRight);
  EXPECT_NEAR(p.min_margin, std::min(std::abs(0.9 - p.steps[0].threshold), std::abs(0.85 - p.steps[1].threshold)),
              1e-6);
  EXPECT_TRUE(m->Validate().ok());
}

TEST(Fit, RejectsBadInput) {
  TrainingSet t = ToyData();
  t.values[3] = std::nan("");
  auto m = FitDecisionTree(t, {});
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(), HasSubstr("fruit_inside"));
  t = ToyData();
  t.values.pop_back();
  EXPECT_THAT(FitDecisionTree(t, {}).status().message(), HasSubstr("expected 7 rows x 2 features"));
  t = ToyData();
  t.values[0] = 1e300;  // not representable as float32
  EXPECT_FALSE(FitDecisionTree(t, {}).ok());
  EXPECT_FALSE(FitDecisionTree(TrainingSet{}, {}).ok());
}

TEST(Model, CheckRowNamesTheProblem) {
  auto m = FitDecisionTree(ToyData(), {});
  ASSERT_TRUE(m.ok());
  EXPECT_THAT(m->CheckRow(std::vector<double>{1.0}).message(), HasSubstr("1 values but the tree expects 2"));
  EXPECT_THAT(m->CheckRow(std::vector<double>{1.0, std::nan("")}).message(), HasSubstr("fruit_inside"));
}

TEST(Model, ValidateCatchesCorruptArrays) {
  auto m = FitDecisionTree(ToyData(), {});
  ASSERT_TRUE(m.ok());
  TreeModel bad = *m;
  bad.children_left[0] = 0;  // a cycle
  EXPECT_FALSE(bad.Validate().ok());
  bad = *m;
  bad.feature[0] = 7;
  EXPECT_THAT(bad.Validate().message(), HasSubstr("feature 7"));
  bad = *m;
  bad.value.pop_back();
  EXPECT_FALSE(bad.Validate().ok());
}

TEST(History, CartesianRowsAndFirstStepCopy) {
  Episode ep = {{"open", {{0.1}, {0.2}}}, {"move", {{0.7}, {0.8}, {0.9}}}};
  auto rows = BuildHistoryRows({ep}, {"door"});
  ASSERT_TRUE(rows.ok()) << rows.status();
  EXPECT_EQ(rows->feature_names, (std::vector<std::string>{"prev_door", "door"}));
  // First skill: 2x2 of itself; second: 2 previous x 3 current.
  ASSERT_EQ(rows->num_rows(), 4 + 6);
  EXPECT_EQ(rows->values[0], 0.1);
  EXPECT_EQ(rows->values[1], 0.1);
  EXPECT_EQ(rows->values[2], 0.1);
  EXPECT_EQ(rows->values[3], 0.2);
  EXPECT_EQ(rows->labels[4], "move");
  EXPECT_EQ(rows->values[8], 0.1);
  EXPECT_EQ(rows->values[9], 0.7);
  EXPECT_EQ(rows->values[18], 0.2);
  EXPECT_EQ(rows->values[19], 0.9);

  HistoryState h;
  EXPECT_EQ(h.Next({0.3}), (std::vector<double>{0.3, 0.3}));
  EXPECT_EQ(h.Next({0.6}), (std::vector<double>{0.3, 0.6}));
  EXPECT_EQ(ResolveFeature(0, 1, true).is_history, true);
  EXPECT_EQ(ResolveFeature(1, 1, true).is_history, false);
  EXPECT_EQ(ResolveFeature(1, 1, true).concept_index, 0);

  Episode bad = {{"open", {{0.1, 0.2}}}};
  EXPECT_THAT(BuildHistoryRows({bad}, {"door"}).status().message(), HasSubstr("expected 1"));
}

TEST(Diagnosis, FindsNearestCorrectLeafAndIntervenes) {
  auto m = FitDecisionTree(ToyData(), {});
  ASSERT_TRUE(m.ok());
  // Door looks closed (wrongly): the tree says "a"; the operator expected "c".
  const std::vector<double> x = {0.3, 0.9};
  ASSERT_EQ(m->classes[m->Predict(x)], "a");
  auto d = Diagnose(*m, x, "c", /*history=*/false, 2);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->divergent_node, 0);
  EXPECT_EQ(d->feature_name, "door_open");
  EXPECT_EQ(d->taken, Branch::kLeft);
  EXPECT_EQ(d->required, Branch::kRight);
  EXPECT_EQ(d->suggested_value, 1.0);
  EXPECT_EQ(d->shared_prefix, 1);
  auto iv = Intervene(*m, x, {{d->feature, d->suggested_value}});
  ASSERT_TRUE(iv.ok());
  EXPECT_EQ(m->classes[iv->after.predicted_class], "c");
  EXPECT_EQ(m->classes[iv->before.predicted_class], "a");

  EXPECT_EQ(Diagnose(*m, x, "a", false, 2).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(Diagnose(*m, x, "zzz", false, 2).status().code(), absl::StatusCode::kInvalidArgument);
  auto edits = ParseEdits(*m, {"door_open=0.95"});
  ASSERT_TRUE(edits.ok());
  EXPECT_EQ((*edits)[0].feature, 0);
  EXPECT_THAT(ParseEdits(*m, {"nope=1"}).status().message(), HasSubstr("unknown concept 'nope'"));
  EXPECT_THAT(ParseEdits(*m, {"door_open=abc"}).status().message(), HasSubstr("not a finite number"));
}

TEST(Export, JsonHasSklearnOrderAndLeafMarkers) {
  auto m = FitDecisionTree(ToyData(), {});
  ASSERT_TRUE(m.ok());
  auto j = nlohmann::json::parse(ExportJson(*m));
  EXPECT_EQ(j["features"][0], "door_open");
  EXPECT_EQ(j["classes"].size(), 3u);
  ASSERT_EQ(j["nodes"].size(), static_cast<size_t>(m->num_nodes()));
  for (int n = 0; n < m->num_nodes(); ++n) {
    EXPECT_EQ(j["nodes"][n]["id"], n);
    EXPECT_EQ(j["nodes"][n]["feature"], m->is_leaf(n) ? -1 : m->feature[n]);
    EXPECT_EQ(j["nodes"][n]["left"], m->children_left[n]);
  }
  const std::string dot = ExportDot(*m, {.decimals = 3, .show_samples = true, .highlight_nodes = {0}});
  EXPECT_THAT(dot, HasSubstr("door_open <= "));
  EXPECT_THAT(dot, HasSubstr("digraph"));
}

}  // namespace
}  // namespace concepttree::tree
