// Node-for-node parity of FitDecisionTree with scikit-learn 1.2.1.
// The cases come from sklearn_reference.py (run by the CTest fixture
// tree_sklearn_reference), which fits sklearn on each generated dataset and dumps its
// tree with bit-exact (hex) floats.
#include <cstdlib>
#include <string>

#include "common/tree/export.h"
#include "common/tree/tree_learner.h"
#include "common/util/csv.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace concepttree::tree {
namespace {

constexpr int kNumCases = 28;  // == NUM_CASES in sklearn_reference.py

std::string CaseDir() {
  const char* d = std::getenv("CT_BINARY_DIR");
  return std::string(d ? d : ".") + "/testdata/sklearn_tree";
}

double Hex(const nlohmann::json& j) { return std::strtod(j.get<std::string>().c_str(), nullptr); }

struct LoadedCase {
  TrainingSet train;
  std::vector<std::vector<double>> test;
  nlohmann::json ref;
};

LoadedCase Load(int i) {
  LoadedCase c;
  const std::string base = CaseDir() + "/case_" + std::to_string(i);
  auto text = util::ReadFile(base + ".json");
  EXPECT_TRUE(text.ok()) << text.status();
  c.ref = nlohmann::json::parse(*text);
  auto csv = util::ReadCsvFile(base + ".csv");
  EXPECT_TRUE(csv.ok()) << csv.status();
  const int label_col = csv->ColumnIndex("label");
  for (int f = 0; f < static_cast<int>(csv->header.size()); ++f)
    if (f != label_col) c.train.feature_names.push_back(csv->header[f]);
  for (size_t r = 0; r < csv->rows.size(); ++r) {
    for (int f = 0; f < static_cast<int>(csv->header.size()); ++f) {
      if (f == label_col) continue;
      c.train.values.push_back(*util::ParseCsvNumber(*csv, r, f));
    }
    c.train.labels.push_back(csv->rows[r][label_col]);
  }
  auto tcsv = util::ReadCsvFile(base + "_test.csv");
  EXPECT_TRUE(tcsv.ok()) << tcsv.status();
  for (size_t r = 0; r < tcsv->rows.size(); ++r) {
    std::vector<double> row;
    for (int f = 0; f < static_cast<int>(tcsv->header.size()); ++f) row.push_back(*util::ParseCsvNumber(*tcsv, r, f));
    c.test.push_back(row);
  }
  return c;
}

TreeOptions Options(const nlohmann::json& p) {
  TreeOptions o;
  o.criterion = *ParseCriterion(p["criterion"].get<std::string>());
  o.class_weight = p["class_weight"].is_null() ? ClassWeight::kNone : ClassWeight::kBalanced;
  o.max_depth = p["max_depth"].is_null() ? 0 : p["max_depth"].get<int>();
  o.random_state = p["random_state"].get<uint32_t>();
  return o;
}

class SklearnParity : public ::testing::TestWithParam<int> {};

TEST_P(SklearnParity, SameTreeNodeForNode) {
  const LoadedCase c = Load(GetParam());
  ASSERT_FALSE(HasFailure());
  const auto& ref = c.ref;
  SCOPED_TRACE(ref["params"].dump());
  auto fitted = FitDecisionTree(c.train, Options(ref["params"]));
  ASSERT_TRUE(fitted.ok()) << fitted.status();
  const TreeModel& m = *fitted;

  EXPECT_EQ(m.classes, ref["classes"].get<std::vector<std::string>>());
  ASSERT_EQ(m.num_nodes(), static_cast<int>(ref["feature"].size()));
  for (int n = 0; n < m.num_nodes(); ++n) {
    SCOPED_TRACE("node " + std::to_string(n));
    ASSERT_EQ(m.children_left[n], ref["children_left"][n].get<int>());
    ASSERT_EQ(m.children_right[n], ref["children_right"][n].get<int>());
    ASSERT_EQ(m.feature[n], ref["feature"][n].get<int>());
    ASSERT_EQ(m.threshold[n], Hex(ref["threshold"][n]));  // exact float64
    EXPECT_EQ(m.impurity[n], Hex(ref["impurity"][n]));
    EXPECT_EQ(m.n_node_samples[n], ref["n_node_samples"][n].get<int64_t>());
    EXPECT_EQ(m.weighted_n_node_samples[n], Hex(ref["weighted_n_node_samples"][n]));
    for (int k = 0; k < m.num_classes(); ++k)
      EXPECT_EQ(m.value[static_cast<size_t>(n) * m.num_classes() + k], Hex(ref["value"][n][k])) << "class " << k;
  }
  for (size_t r = 0; r < c.test.size(); ++r) {
    EXPECT_EQ(m.Apply(c.test[r]), ref["apply"][r].get<int>()) << "test row " << r;
    EXPECT_EQ(m.classes[m.Predict(c.test[r])], ref["predict"][r].get<std::string>()) << "test row " << r;
    const auto proba = m.PredictProba(c.test[r]);
    for (int k = 0; k < m.num_classes(); ++k) EXPECT_EQ(proba[k], Hex(ref["proba"][r][k]));
  }
  EXPECT_EQ(ExportText(m), ref["export_text"].get<std::string>());
  TextExportOptions wopt;
  wopt.show_weights = true;
  wopt.max_depth = 3;
  wopt.decimals = 4;
  EXPECT_EQ(ExportText(m, wopt), ref["export_text_weights"].get<std::string>());
}

INSTANTIATE_TEST_SUITE_P(Generated, SklearnParity, ::testing::Range(0, kNumCases));

}  // namespace
}  // namespace concepttree::tree
