#include "common/concept/concept_layer.h"

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::concept_layer {
namespace {

using ::testing::HasSubstr;

Eigen::MatrixXd RandomMatrix(int r, int c, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> nd(0.0, scale);
  Eigen::MatrixXd m(r, c);
  for (int j = 0; j < c; ++j)
    for (int i = 0; i < r; ++i) m(i, j) = nd(rng);
  return m;
}

struct Problem {
  ConceptLayer layer;
  SkillHead head;
  Eigen::MatrixXd H, Y;
  std::vector<int> skills;
};

Problem MakeProblem(uint64_t seed, int n = 7, int d = 5, int m = 4, int k = 3) {
  std::mt19937_64 rng(seed);
  Problem pr;
  pr.layer.W = RandomMatrix(m, d, rng, 0.5);
  pr.layer.p = RandomMatrix(m, 1, rng, 0.5).col(0).array() + 1.0;
  pr.layer.q = RandomMatrix(m, 1, rng, 0.5).col(0);
  pr.head.A = RandomMatrix(k, m, rng);
  pr.head.b = RandomMatrix(k, 1, rng).col(0);
  pr.H = RandomMatrix(n, d, rng);
  pr.Y.resize(n, m);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) pr.Y(i, j) = (j == 0) ? u(rng) : (u(rng) < 0.5 ? 0.0 : 1.0);
  for (int i = 0; i < n; ++i) pr.skills.push_back(static_cast<int>(rng() % k));
  return pr;
}

TEST(ConceptLayerTest, ForwardMatchesDefinitionAndBatch) {
  Problem pr = MakeProblem(1);
  auto batch = pr.layer.ForwardBatch(pr.H);
  ASSERT_TRUE(batch.ok()) << batch.status();
  ASSERT_EQ(batch->rows(), pr.H.rows());
  ASSERT_EQ(batch->cols(), pr.layer.num_concepts());
  for (int i = 0; i < pr.H.rows(); ++i) {
    Eigen::VectorXd h = pr.H.row(i).transpose();
    auto c = pr.layer.Forward(h);
    ASSERT_TRUE(c.ok()) << c.status();
    for (int k = 0; k < pr.layer.num_concepts(); ++k) {
      const double z = pr.layer.W.row(k).dot(h);
      const double want = 1.0 / (1.0 + std::exp(-(pr.layer.p(k) * z + pr.layer.q(k))));
      EXPECT_NEAR((*c)(k), want, 1e-15);
      EXPECT_NEAR((*batch)(i, k), want, 1e-15);
    }
  }
}

TEST(ConceptLayerTest, ForwardIsStableForLargeLogits) {
  ConceptLayer layer{Eigen::MatrixXd::Constant(2, 1, 1.0), Eigen::Vector2d(1000.0, -1000.0),
                     Eigen::Vector2d::Zero()};
  auto c = layer.Forward(Eigen::VectorXd::Constant(1, 1.0));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)(0), 1.0);
  EXPECT_EQ((*c)(1), 0.0);
}

TEST(ConceptLayerTest, LossMatchesDefinition) {
  Problem pr = MakeProblem(2);
  for (BceReduction red : {BceReduction::kMeanOverConcepts, BceReduction::kSumOverConcepts}) {
    LossConfig cfg{0.3, red};
    auto parts = ComputeLoss(pr.layer, pr.head, pr.H, pr.Y, pr.skills, cfg);
    ASSERT_TRUE(parts.ok()) << parts.status();
    const Eigen::MatrixXd C = *pr.layer.ForwardBatch(pr.H);
    const Eigen::MatrixXd S = *pr.head.Logits(C);
    double bce = 0, ce = 0;
    for (int i = 0; i < C.rows(); ++i) {
      for (int k = 0; k < C.cols(); ++k) {
        bce -= pr.Y(i, k) * std::log(C(i, k)) + (1 - pr.Y(i, k)) * std::log(1 - C(i, k));
      }
      ce -= std::log(std::exp(S(i, pr.skills[i])) / S.row(i).array().exp().sum());
    }
    const double n = static_cast<double>(C.rows());
    bce /= (red == BceReduction::kMeanOverConcepts) ? n * C.cols() : n;
    ce /= n;
    EXPECT_NEAR(parts->bce, bce, 1e-12);
    EXPECT_NEAR(parts->ce, ce, 1e-12);
    EXPECT_NEAR(parts->loss, bce + 0.3 * ce, 1e-12);
  }
}

// Central finite differences on every parameter entry.
void CheckGradients(const Problem& pr0, const LossConfig& cfg) {
  Problem pr = pr0;
  Gradients g;
  auto parts = ComputeLossAndGradients(pr.layer, pr.head, pr.H, pr.Y, pr.skills, cfg, &g);
  ASSERT_TRUE(parts.ok()) << parts.status();
  auto loss = [&]() {
    return ComputeLoss(pr.layer, pr.head, pr.H, pr.Y, pr.skills, cfg).value().loss;
  };
  const double h = 1e-5;
  int checked = 0;
  auto check_block = [&](auto& param, const auto& grad, const char* name) {
    ASSERT_EQ(param.rows(), grad.rows()) << name;
    ASSERT_EQ(param.cols(), grad.cols()) << name;
    for (Eigen::Index c = 0; c < param.cols(); ++c) {
      for (Eigen::Index r = 0; r < param.rows(); ++r) {
        const double orig = param(r, c);
        param(r, c) = orig + h;
        const double lp = loss();
        param(r, c) = orig - h;
        const double lm = loss();
        param(r, c) = orig;
        const double fd = (lp - lm) / (2 * h);
        const double an = grad(r, c);
        const double scale = std::max({std::abs(fd), std::abs(an), 1e-3});
        EXPECT_LE(std::abs(fd - an), 1e-6 * scale)
            << name << "(" << r << "," << c << "): analytic " << an << " vs fd " << fd
            << " lambda=" << cfg.lambda;
        ++checked;
      }
    }
  };
  check_block(pr.layer.W, g.W, "W");
  check_block(pr.layer.p, g.p, "p");
  check_block(pr.layer.q, g.q, "q");
  check_block(pr.head.A, g.A, "A");
  check_block(pr.head.b, g.b, "b");
  EXPECT_EQ(checked, 4 * 5 + 4 + 4 + 3 * 4 + 3);
}

TEST(ConceptLayerTest, GradientsMatchFiniteDifferences) {
  for (uint64_t seed : {3, 4}) {
    Problem pr = MakeProblem(seed);
    CheckGradients(pr, LossConfig{0.7, BceReduction::kMeanOverConcepts});
    CheckGradients(pr, LossConfig{0.0, BceReduction::kMeanOverConcepts});
    CheckGradients(pr, LossConfig{1.3, BceReduction::kSumOverConcepts});
  }
}

TEST(ConceptLayerTest, LambdaZeroGradientsIgnoreTheHead) {
  Problem pr = MakeProblem(5);
  Problem other = MakeProblem(6);  // different A, b
  const LossConfig cfg{0.0, BceReduction::kMeanOverConcepts};
  Gradients g1, g2, g3;
  ASSERT_TRUE(ComputeLossAndGradients(pr.layer, pr.head, pr.H, pr.Y, pr.skills, cfg, &g1).ok());
  ASSERT_TRUE(ComputeLossAndGradients(pr.layer, other.head, pr.H, pr.Y, pr.skills, cfg, &g2).ok());
  // No skill labels at all: pure BCE.
  auto pure = ComputeLossAndGradients(pr.layer, SkillHead{}, pr.H, pr.Y, {}, cfg, &g3);
  ASSERT_TRUE(pure.ok()) << pure.status();
  EXPECT_EQ(pure->ce, 0.0);
  EXPECT_TRUE(g1.W == g2.W && g1.p == g2.p && g1.q == g2.q);
  EXPECT_TRUE(g1.W == g3.W && g1.p == g3.p && g1.q == g3.q);
  EXPECT_TRUE(g1.A.isZero(0.0) && g1.b.isZero(0.0));
  // And with lambda > 0 the head does matter.
  Gradients g4, g5;
  const LossConfig cfg2{0.5, BceReduction::kMeanOverConcepts};
  ASSERT_TRUE(ComputeLossAndGradients(pr.layer, pr.head, pr.H, pr.Y, pr.skills, cfg2, &g4).ok());
  ASSERT_TRUE(
      ComputeLossAndGradients(pr.layer, other.head, pr.H, pr.Y, pr.skills, cfg2, &g5).ok());
  EXPECT_FALSE(g4.W == g5.W);
}

TEST(ConceptLayerTest, BadInputsAreRejected) {
  Problem pr = MakeProblem(7);
  const LossConfig cfg{0.2, BceReduction::kMeanOverConcepts};
  auto expect_error = [&](const Problem& p, const LossConfig& c, const std::string& fragment) {
    auto r = ComputeLoss(p.layer, p.head, p.H, p.Y, p.skills, c);
    ASSERT_FALSE(r.ok()) << "expected an error mentioning '" << fragment << "'";
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(fragment));
  };
  {
    Problem p = pr;
    p.H = Eigen::MatrixXd::Zero(7, 6);
    expect_error(p, cfg, "expects d=5");
  }
  {
    Problem p = pr;
    p.H(2, 3) = std::numeric_limits<double>::quiet_NaN();
    expect_error(p, cfg, "features(2,3)");
  }
  {
    Problem p = pr;
    p.Y(1, 2) = 1.5;
    expect_error(p, cfg, "not in [0,1]");
    p.Y(1, 2) = std::numeric_limits<double>::quiet_NaN();
    expect_error(p, cfg, "not in [0,1]");
  }
  {
    Problem p = pr;
    p.Y = Eigen::MatrixXd::Zero(7, 3);
    expect_error(p, cfg, "concept labels are 7x3");
  }
  {
    Problem p = pr;
    p.skills[4] = 3;
    expect_error(p, cfg, "skill label of sample 4 is 3");
    p.skills[4] = -1;
    expect_error(p, cfg, "is -1");
  }
  {
    Problem p = pr;
    p.skills.pop_back();
    expect_error(p, cfg, "6 skill labels for 7 samples");
    p.skills.clear();
    expect_error(p, cfg, "required when lambda > 0");
  }
  {
    Problem p = pr;
    p.H.resize(0, 5);
    p.Y.resize(0, 4);
    p.skills.clear();
    expect_error(p, LossConfig{0.0}, "no training samples");
  }
  expect_error(pr, LossConfig{-1.0}, "lambda");
  {
    Problem p = pr;
    p.layer.p.resize(3);
    expect_error(p, cfg, "p has 3");
  }
  {
    Problem p = pr;
    p.head.A = Eigen::MatrixXd::Zero(3, 2);
    expect_error(p, cfg, "skill head takes 2 concepts");
  }
  EXPECT_FALSE(pr.layer.Forward(Eigen::VectorXd::Zero(4)).ok());
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(5);
  bad(0) = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(pr.layer.Forward(bad).ok());
  EXPECT_FALSE(ConceptLayer{}.ForwardBatch(pr.H).ok());
}

TEST(ConceptLayerTest, ConceptAccuracyCountsThresholdedAgreement) {
  ConceptLayer layer{Eigen::MatrixXd::Identity(2, 2), Eigen::Vector2d(1, 1),
                     Eigen::Vector2d(0, 0)};
  Eigen::MatrixXd H(4, 2);
  H << 1, 1, -1, 1, 1, -1, -1, -1;
  Eigen::MatrixXd Y(4, 2);
  Y << 1, 1, 0, 0, 1, 0, 1, 0;  // concept 0: 3/4 right, concept 1: 3/4 right
  auto acc = ConceptAccuracy(layer, H, Y);
  ASSERT_TRUE(acc.ok()) << acc.status();
  EXPECT_DOUBLE_EQ((*acc)(0), 0.75);
  EXPECT_DOUBLE_EQ((*acc)(1), 0.75);
}

}  // namespace
}  // namespace concepttree::concept_layer
