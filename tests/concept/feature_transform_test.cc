#include "common/concept/feature_transform.h"

#include <random>

#include "common/concept/trainer.h"
#include "gtest/gtest.h"

namespace concepttree::concept_layer {
namespace {

Eigen::MatrixXd RandomFeatures(int n, int d, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd H(n, d);
  for (int j = 0; j < d; ++j) {
    const double scale = 0.1 + j % 7, shift = 3.0 * (j % 5);
    for (int i = 0; i < n; ++i) H(i, j) = shift + scale * g(rng);
  }
  return H;
}

TEST(FeatureTransformTest, StandardisesAndFoldsExactly) {
  Eigen::MatrixXd H = RandomFeatures(60, 9, 1);
  H.col(4).setConstant(2.5);  // a constant feature gets weight 0
  auto t = FitFeatureTransform(H, {.standardize = true, .max_dim = 512});
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_FALSE(t->projects());
  EXPECT_EQ(t->inv_scale(4), 0.0);
  const Eigen::MatrixXd Z = t->Apply(H);
  for (int j = 0; j < 9; ++j) {
    EXPECT_NEAR(Z.col(j).mean(), 0.0, 1e-12);
    if (j != 4) {
      EXPECT_NEAR(Z.col(j).squaredNorm() / 60.0, 1.0, 1e-9);
    }
  }
  const ConceptLayer lz = InitialLayer(9, 3, 7);
  ConceptLayer lzq = lz;
  lzq.p << 1.5, -0.5, 2.0;
  lzq.q << 0.1, 0.2, -0.3;
  const ConceptLayer folded = t->FoldIntoLayer(lzq);
  const Eigen::MatrixXd want = lzq.ForwardBatch(Z).value();
  const Eigen::MatrixXd got = folded.ForwardBatch(H).value();
  EXPECT_LT((want - got).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(FeatureTransformTest, WideFeaturesAreProjectedOntoPrincipalComponents) {
  // 40 samples of 300-d features that live in a 5-d subspace plus a little noise.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd basis(5, 300), coef(40, 5);
  for (int i = 0; i < basis.size(); ++i) basis.data()[i] = g(rng);
  for (int i = 0; i < coef.size(); ++i) coef.data()[i] = g(rng);
  Eigen::MatrixXd H = coef * basis;
  for (int i = 0; i < H.size(); ++i) H.data()[i] += 1e-3 * g(rng);
  auto t = FitFeatureTransform(H, {.standardize = true, .max_dim = 16});
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_TRUE(t->projects());
  EXPECT_EQ(t->output_dim(), 16);
  const Eigen::MatrixXd Z = t->Apply(H);
  // Components are uncorrelated, centred, with mean variance 1, largest first.
  const Eigen::MatrixXd cov = Z.transpose() * Z / 40.0;
  EXPECT_NEAR(cov.diagonal().mean(), 1.0, 1e-9);
  for (int a = 0; a < 16; ++a)
    for (int b = 0; b < 16; ++b)
      if (a != b) {
        EXPECT_NEAR(cov(a, b), 0.0, 1e-8);
      }
  for (int a = 1; a < 16; ++a) EXPECT_GE(cov(a - 1, a - 1), cov(a, a) - 1e-9);
  // The first five carry (almost) everything.
  EXPECT_GT(cov.diagonal().head(5).sum() / cov.diagonal().sum(), 0.999);
  // Folding is exact on the raw features.
  const ConceptLayer lz = InitialLayer(16, 2, 1);
  const ConceptLayer folded = t->FoldIntoLayer(lz);
  EXPECT_EQ(folded.input_dim(), 300);
  EXPECT_LT((lz.ForwardBatch(Z).value() - folded.ForwardBatch(H).value()).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(FeatureTransformTest, TrainWithTransformReadsRawFeatures) {
  // A concept that is a threshold on a badly scaled, offset feature.
  Eigen::MatrixXd H = RandomFeatures(200, 6, 5);
  H.col(2) = H.col(2) * 1000.0 + Eigen::VectorXd::Constant(200, 5e4);
  Eigen::MatrixXd Y(200, 1);
  const double mid = H.col(2).mean();
  for (int i = 0; i < 200; ++i) Y(i, 0) = H(i, 2) > mid ? 1.0 : 0.0;
  auto t = FitFeatureTransform(H, {});
  ASSERT_TRUE(t.ok());
  TrainOptions o;
  o.lambda = 0;
  o.steps = 800;
  o.learning_rate = 0.02;
  auto r = TrainWithTransform(*t, H, Y, {}, o);
  ASSERT_TRUE(r.ok()) << r.status();
  const Eigen::MatrixXd c = r->layer.ForwardBatch(H).value();
  int right = 0;
  for (int i = 0; i < 200; ++i) right += (c(i, 0) > 0.5) == (Y(i, 0) > 0.5);
  EXPECT_GE(right, 196);
  // Wrong width is refused by name.
  auto bad = TrainWithTransform(*t, H.leftCols(5), Y, {}, o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("6-d"), std::string::npos);
}

TEST(FeatureTransformTest, WeightDecayAndLabelSmoothingAreValidated) {
  const Eigen::MatrixXd H = RandomFeatures(20, 3, 2);
  const Eigen::MatrixXd Y = Eigen::MatrixXd::Zero(20, 2);
  TrainOptions o;
  o.lambda = 0;
  o.steps = 5;
  o.label_smoothing = 0.5;
  EXPECT_FALSE(Train(H, Y, {}, o).ok());
  o.label_smoothing = 0.1;
  o.weight_decay = -1;
  EXPECT_FALSE(Train(H, Y, {}, o).ok());
  o.weight_decay = 1e-3;
  EXPECT_TRUE(Train(H, Y, {}, o).ok());
  EXPECT_FALSE(FitFeatureTransform(Eigen::MatrixXd(0, 3), {}).ok());
}

}  // namespace
}  // namespace concepttree::concept_layer
