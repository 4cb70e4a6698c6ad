// Counterfactuals are exact: for a row and a skill, no smaller set of concept edits makes the
// tree choose the skill, and among the smallest sets none changes the concepts less in total —
// checked against a brute force over every subset of concepts and every value that crosses a
// threshold (where the optimum must lie), on trees fitted to random data.
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "common/tree/counterfactual.h"
#include "common/tree/tree_learner.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::tree {
namespace {

TreeModel Fit(int features, int depth, uint32_t seed, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TrainingSet data;
  for (int k = 0; k < features; ++k) data.feature_names.push_back("c" + std::to_string(k));
  for (int r = 0; r < 150; ++r) {
    double s = 0;
    for (int k = 0; k < features; ++k) {
      const double v = u(*rng);
      data.values.push_back(v);
      s += v * (k + 1);
    }
    data.labels.push_back(std::string(1, static_cast<char>('a' + static_cast<int>(s * 2) % 4)));
  }
  TreeOptions opt;
  opt.max_depth = depth;
  opt.random_state = seed;
  auto m = FitDecisionTree(data, opt);
  EXPECT_TRUE(m.ok()) << m.status();
  return *m;
}

// Every value a feature can be set to that matters: the original, and the float32 values just
// at or below and just above each of its thresholds.
std::vector<std::vector<double>> Candidates(const TreeModel& m) {
  std::vector<std::set<double>> c(m.num_features());
  for (int n = 0; n < m.num_nodes(); ++n) {
    if (m.is_leaf(n)) continue;
    const double t = m.threshold[n];
    float below = static_cast<float>(t);
    if (below > t) below = std::nextafter(below, -std::numeric_limits<float>::infinity());
    float above = static_cast<float>(t);
    if (above <= t) above = std::nextafter(above, std::numeric_limits<float>::infinity());
    c[m.feature[n]].insert(below);
    c[m.feature[n]].insert(above);
  }
  std::vector<std::vector<double>> out(m.num_features());
  for (int f = 0; f < m.num_features(); ++f) out[f].assign(c[f].begin(), c[f].end());
  return out;
}

struct Best {
  int edits = std::numeric_limits<int>::max();
  double change = std::numeric_limits<double>::infinity();
};

// Brute force: every subset of features, every combination of their candidate values.
Best BruteForce(const TreeModel& m, std::vector<double> row, int cls) {
  const auto cand = Candidates(m);
  const int f = m.num_features();
  Best best;
  for (int mask = 0; mask < (1 << f); ++mask) {
    std::vector<int> feats;
    for (int k = 0; k < f; ++k)
      if (mask & (1 << k)) feats.push_back(k);
    const int size = static_cast<int>(feats.size());
    if (size > best.edits) continue;
    std::vector<size_t> idx(feats.size(), 0);
    std::vector<double> x = row;
    while (true) {
      double change = 0;
      bool all_change = true;
      for (size_t i = 0; i < feats.size(); ++i) {
        x[feats[i]] = cand[feats[i]].empty() ? row[feats[i]] : cand[feats[i]][idx[i]];
        all_change = all_change && static_cast<float>(x[feats[i]]) != static_cast<float>(row[feats[i]]);
        change += std::abs(x[feats[i]] - row[feats[i]]);
      }
      if (all_change && m.Predict(x) == cls && (size < best.edits || (size == best.edits && change < best.change))) {
        best.edits = size;
        best.change = change;
      }
      size_t i = 0;
      while (i < idx.size() && ++idx[i] >= std::max<size_t>(cand[feats[i]].size(), 1)) idx[i++] = 0;
      if (i == idx.size()) break;
    }
  }
  return best;
}

TEST(Counterfactual, IsTheFewestEditsThenTheSmallestChangeOverAllLeaves) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int checked = 0, multi = 0;
  for (int t = 0; t < 6; ++t) {
    const TreeModel m = Fit(3 + t % 2, 3 + t % 3, static_cast<uint32_t>(t), &rng);
    for (int r = 0; r < 12; ++r) {
      std::vector<double> x(m.num_features());
      for (double& v : x) v = u(rng);
      for (int cls = 0; cls < m.num_classes(); ++cls) {
        auto cf = FindCounterfactual(m, x, m.classes[cls]);
        if (!cf.ok()) {
          ASSERT_EQ(cf.status().code(), absl::StatusCode::kNotFound) << cf.status();
          continue;
        }
        ASSERT_EQ(cf->after.predicted_class, cls);
        ASSERT_EQ(cf->after.leaf, cf->target_leaf);
        ASSERT_EQ(cf->before.size(), cf->edits.size());
        if (m.Predict(x) == cls) {
          EXPECT_TRUE(cf->edits.empty()) << "already chosen: nothing has to change";
          continue;
        }
        const Best brute = BruteForce(m, x, cls);
        EXPECT_EQ(static_cast<int>(cf->edits.size()), brute.edits) << "tree " << t << " row " << r;
        EXPECT_NEAR(cf->total_change, brute.change, 1e-6) << "tree " << t << " row " << r;
        ++checked;
        multi += cf->edits.size() > 1;
      }
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_GT(multi, 0);
}

TEST(Counterfactual, RefusesWhatTheTreeCannotSay) {
  std::mt19937 rng(3);
  const TreeModel m = Fit(3, 3, 0, &rng);
  const std::vector<double> x = {0.5, 0.5, 0.5};
  EXPECT_EQ(FindCounterfactual(m, x, "fly(away)").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FindCounterfactual(m, std::vector<double>{0.5}, "a").status().code(), absl::StatusCode::kInvalidArgument);
  TreeModel narrowed = m;
  narrowed.classes.push_back("z");  // a class no leaf predicts
  narrowed.value.clear();
  const size_t c = m.classes.size();
  for (size_t n = 0; n < static_cast<size_t>(m.num_nodes()); ++n) {
    narrowed.value.insert(narrowed.value.end(), m.value.begin() + static_cast<long>(n * c),
                          m.value.begin() + static_cast<long>((n + 1) * c));
    narrowed.value.push_back(0.0);
  }
  ASSERT_TRUE(narrowed.Validate().ok()) << narrowed.Validate();
  auto none = FindCounterfactual(narrowed, x, "z");
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(none.status().message()), ::testing::HasSubstr("no leaf of the tree predicts 'z'"));
}

}  // namespace
}  // namespace concepttree::tree
