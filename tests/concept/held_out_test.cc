#include "common/concept/held_out.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/concept/trainer.h"

namespace concepttree::concept_layer {
namespace {

using ::testing::HasSubstr;

// A layer whose single concept reads sigmoid(q): q encodes which rows trained it.
ConceptLayer ConstantLayer(int d, double q) {
  ConceptLayer l;
  l.W = Eigen::MatrixXd::Zero(1, d);
  l.p = Eigen::VectorXd::Ones(1);
  l.q = Eigen::VectorXd::Constant(1, q);
  return l;
}

TEST(HeldOutConcepts, EachGroupIsReadByALayerTrainedWithoutIt) {
  const Eigen::MatrixXd h = Eigen::MatrixXd::Random(7, 3);
  const std::vector<int> group = {0, 0, 2, 2, 2, 5, 0};
  std::vector<std::vector<bool>> masks;
  auto train = [&](const std::vector<bool>& keep) -> absl::StatusOr<ConceptLayer> {
    masks.push_back(keep);
    double left_out = -1;
    for (size_t i = 0; i < keep.size(); ++i)
      if (!keep[i]) left_out = group[i];
    return ConstantLayer(3, left_out);
  };
  auto c = HeldOutConcepts(h, group, train);
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_EQ(masks.size(), 3u);  // groups 0, 2, 5 in increasing order
  for (size_t k = 0; k < masks.size(); ++k) {
    const int g = std::vector<int>{0, 2, 5}[k];
    for (size_t i = 0; i < group.size(); ++i) EXPECT_EQ(masks[k][i], group[i] != g) << "group " << g << " row " << i;
  }
  ASSERT_EQ(c->rows(), 7);
  ASSERT_EQ(c->cols(), 1);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR((*c)(i, 0), 1.0 / (1.0 + std::exp(-group[i])), 1e-12) << "row " << i;
}

TEST(HeldOutConcepts, HeldOutValuesOfARealLayerAreWorseThanInSample) {
  // Two groups whose label is tied to a feature that flips its meaning between them: in
  // sample the layer fits both; held out, each group is read by the other's rule.
  const int n = 40;
  Eigen::MatrixXd h(n, 2), y(n, 1);
  std::vector<int> group(n);
  for (int i = 0; i < n; ++i) {
    group[i] = i < n / 2 ? 0 : 1;
    const double x = (i % 2) ? 1.0 : -1.0;
    h(i, 0) = x;
    h(i, 1) = group[i] ? 1.0 : -1.0;
    y(i, 0) = group[i] ? (x < 0) : (x > 0);  // XOR of the two features
  }
  TrainOptions opt;
  opt.lambda = 0;
  opt.steps = 300;
  opt.learning_rate = 0.05;
  auto train = [&](const std::vector<bool>& keep) -> absl::StatusOr<ConceptLayer> {
    std::vector<int> rows;
    for (int i = 0; i < n; ++i)
      if (keep[i]) rows.push_back(i);
    Eigen::MatrixXd hk(rows.size(), 2), yk(rows.size(), 1);
    for (size_t k = 0; k < rows.size(); ++k) hk.row(k) = h.row(rows[k]), yk.row(k) = y.row(rows[k]);
    auto r = Train(hk, yk, {}, opt);
    if (!r.ok()) return r.status();
    return r->layer;
  };
  auto held = HeldOutConcepts(h, group, train);
  ASSERT_TRUE(held.ok()) << held.status();
  int right = 0;
  for (int i = 0; i < n; ++i) right += ((*held)(i, 0) > 0.5) == (y(i, 0) > 0.5);
  EXPECT_EQ(right, 0) << "each group's rule is the opposite of the other's";
}

TEST(HeldOutConcepts, RefusesBadGroups) {
  const Eigen::MatrixXd h = Eigen::MatrixXd::Zero(3, 2);
  auto never = [](const std::vector<bool>&) -> absl::StatusOr<ConceptLayer> { return ConstantLayer(2, 0); };
  auto a = HeldOutConcepts(h, {0, 1}, never);
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(a.status().message()), HasSubstr("2 group ids for 3 feature rows"));
  auto b = HeldOutConcepts(h, {0, -1, 1}, never);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(b.status().message()), HasSubstr("row 1 has group id -1"));
  auto c = HeldOutConcepts(h, {4, 4, 4}, never);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(c.status().message()), HasSubstr("at least two groups"));
  auto failing = [](const std::vector<bool>&) -> absl::StatusOr<ConceptLayer> {
    return absl::CancelledError("training canceled");
  };
  EXPECT_EQ(HeldOutConcepts(h, {0, 1, 1}, failing).status().code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace concepttree::concept_layer
