// Uncertainty gating's curve on hand-made decisions: what each bound sends and catches, the
// bound that catches 90 % of the errors, ties, and paths without tests (never sent).
#include "common/experiment/gating.h"

#include <limits>

#include "gtest/gtest.h"

namespace concepttree::experiment {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<GatedDecision> Decisions() {
  // margin, confidence, wrong
  return {{0.01, 0.55, true}, {0.02, 0.60, false}, {0.02, 0.70, true}, {0.10, 0.90, false},
          {0.20, 0.95, true}, {0.30, 0.99, false}, {kInf, 1.0, false}, {0.40, 0.97, false}};
}

TEST(Gating, TheCurveSendsAndCatchesByTheBound) {
  const std::vector<GatingPoint> c = GatingCurve(Decisions(), GatingSignal::kMargin);
  ASSERT_EQ(c.size(), 7u);  // (nothing sent) + 6 distinct finite margins; the path without tests never goes
  EXPECT_EQ(c[0].sent, 0);
  EXPECT_EQ(c[0].caught, 0);
  EXPECT_DOUBLE_EQ(c[1].sent, 1.0 / 8);
  EXPECT_DOUBLE_EQ(c[1].caught, 1.0 / 3);
  EXPECT_DOUBLE_EQ(c[2].sent, 3.0 / 8);  // the tie at 0.02 goes together
  EXPECT_DOUBLE_EQ(c[2].caught, 2.0 / 3);
  EXPECT_GT(c[2].bound, 0.02);
  EXPECT_LT(c[2].bound, 0.0200001);
  EXPECT_DOUBLE_EQ(c.back().sent, 7.0 / 8);
  EXPECT_DOUBLE_EQ(c.back().caught, 1.0);

  auto p = BoundCatching(Decisions(), GatingSignal::kMargin, 0.9);
  ASSERT_TRUE(p.has_value());
  EXPECT_GT(p->bound, 0.20);
  EXPECT_LT(p->bound, 0.2000001);
  EXPECT_DOUBLE_EQ(p->sent, 5.0 / 8);
  auto q = BoundCatching(Decisions(), GatingSignal::kConfidence, 0.9);
  ASSERT_TRUE(q.has_value());
  EXPECT_DOUBLE_EQ(q->sent, 5.0 / 8);  // 0.55 .. 0.95
  EXPECT_DOUBLE_EQ(CaughtWhenSending(c, 0.3), 2.0 / 3);
}

TEST(Gating, WithoutErrorsThereIsNoBoundToReport) {
  std::vector<GatedDecision> d = {{0.1, 0.8, false}, {0.2, 0.9, false}};
  EXPECT_FALSE(BoundCatching(d, GatingSignal::kMargin, 0.9).has_value());
  EXPECT_TRUE(GatingCurve({}, GatingSignal::kMargin).empty());
  // An error on a path without tests cannot be caught by any margin.
  std::vector<GatedDecision> e = {{kInf, 1.0, true}, {0.1, 0.8, false}};
  EXPECT_FALSE(BoundCatching(e, GatingSignal::kMargin, 0.9).has_value());
}

}  // namespace
}  // namespace concepttree::experiment
