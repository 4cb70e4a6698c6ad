#include "common/linear/sparse_linear.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "common/linear/standardizer.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::linear {
namespace {

using ::testing::HasSubstr;

// k classes; class means on the first `informative` columns, the rest noise.
LabeledData MakeData(int n, int d, int k, int informative, double sep, uint64_t seed,
                     uint64_t mean_seed = 77) {
  std::mt19937_64 mrng(mean_seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::MatrixXd mu = Eigen::MatrixXd::Zero(k, d);
  for (int c = 0; c < k; ++c)
    for (int j = 0; j < informative; ++j) mu(c, j) = sep * nd(mrng);
  std::mt19937_64 rng(seed);
  LabeledData data;
  data.X.resize(n, d);
  for (int i = 0; i < n; ++i) {
    const int c = static_cast<int>(rng() % k);
    data.y.push_back(c);
    for (int j = 0; j < d; ++j) data.X(i, j) = mu(c, j) + nd(rng) + 0.1 * j;
  }
  return data;
}

TEST(StandardizerTest, MeanUnbiasedStdAndConstantColumns) {
  Eigen::MatrixXd X(4, 3);
  X << 1, 5, 2, 2, 5, 4, 3, 5, 6, 4, 5, 8;
  auto s = Standardizer::Fit(X);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_DOUBLE_EQ(s->mean(0), 2.5);
  EXPECT_DOUBLE_EQ(s->scale(0), std::sqrt(5.0 / 3.0));  // unbiased: Σ(x-x̄)² = 5, n-1 = 3
  EXPECT_DOUBLE_EQ(s->scale(2), 2.0 * std::sqrt(5.0 / 3.0));
  EXPECT_TRUE(s->constant[1]);
  EXPECT_FALSE(s->constant[0]);
  Eigen::MatrixXd Xt(1, 3);
  Xt << 2.5, 7.0, 5.0;
  auto t = s->Transform(Xt);
  ASSERT_TRUE(t.ok());
  EXPECT_DOUBLE_EQ((*t)(0, 0), 0.0);
  EXPECT_DOUBLE_EQ((*t)(0, 1), 0.0);  // constant column → 0 whatever the value
  EXPECT_DOUBLE_EQ((*t)(0, 2), 0.0);
  EXPECT_FALSE(Standardizer::Fit(Eigen::MatrixXd::Zero(1, 3)).ok());
  EXPECT_FALSE(s->Transform(Eigen::MatrixXd::Zero(2, 2)).ok());
  Xt(0, 0) = std::numeric_limits<double>::quiet_NaN();
  auto bad = s->Transform(Xt);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("X(0,0)"));
}

TEST(LambdaMaxTest, FormulaAndZeroSolutionBoundary) {
  LabeledData data = MakeData(300, 6, 3, 3, 1.0, 1);
  Eigen::MatrixXd Xs = *Standardizer::Fit(data.X)->Transform(data.X);
  const double alpha = 0.9;
  auto lmax = LambdaMax(Xs, data.y, 3, alpha);
  ASSERT_TRUE(lmax.ok()) << lmax.status();
  // Brute force max_{j,k} |Σ_i x_ij (Y_ik − Ȳ_k)| / n / α.
  Eigen::VectorXd ybar = Eigen::VectorXd::Zero(3);
  for (int c : data.y) ybar(c) += 1.0 / 300;
  double best = 0;
  for (int j = 0; j < 6; ++j) {
    for (int k = 0; k < 3; ++k) {
      double s = 0;
      for (int i = 0; i < 300; ++i) s += Xs(i, j) * ((data.y[i] == k) - ybar(k));
      best = std::max(best, std::abs(s));
    }
  }
  EXPECT_NEAR(*lmax, best / 300 / alpha, 1e-12);
  // W = 0 with the bias at log class priors is optimal exactly for λ >= λ_max.
  Eigen::VectorXd b = ybar.array().log();
  const Eigen::MatrixXd W0 = Eigen::MatrixXd::Zero(3, 6);
  EXPECT_LT(*OptimalityViolation(Xs, data.y, W0, b, *lmax, alpha), 1e-12);
  EXPECT_GT(*OptimalityViolation(Xs, data.y, W0, b, 0.9 * *lmax, alpha), 1e-3);
  // α below 0.001 is clamped in the denominator.
  EXPECT_NEAR(*LambdaMax(Xs, data.y, 3, 0.0), best / 300 / 0.001, 1e-9);
}

TEST(SparseLinearTest, ObjectiveMatchesDefinition) {
  Eigen::MatrixXd X(2, 2);
  X << 1, 0, 0, -1;
  std::vector<int> y = {0, 1};
  Eigen::MatrixXd W(2, 2);
  W << 1, -2, 0, 0.5;
  Eigen::VectorXd b(2);
  b << 0.1, -0.1;
  // logits row0: [1.1, -0.1], row1: [2-(-0.1)... compute explicitly.
  double ce = 0;
  for (int i = 0; i < 2; ++i) {
    Eigen::VectorXd s = W * X.row(i).transpose() + b;
    ce += std::log(s.array().exp().sum()) - s(y[i]);
  }
  ce /= 2;
  const double lam = 0.3, alpha = 0.7;
  const double want = ce + lam * alpha * 3.5 + 0.5 * lam * (1 - alpha) * (1 + 4 + 0.25);
  EXPECT_NEAR(*ElasticNetObjective(X, y, W, b, lam, alpha), want, 1e-14);
}

TEST(SparseLinearTest, FitPredictAndProba) {
  LabeledData train = MakeData(500, 10, 3, 4, 1.5, 2);
  LabeledData test = MakeData(300, 10, 3, 4, 1.5, 3);
  SagaOptions opt;
  opt.seed = 1;
  opt.batch_size = 64;  // 256 gives only 2 steps per epoch on 500 rows: too slow for 1000 epochs
  FitInfo info;
  auto model = FitAtLambda(train, 3, 0.01, opt, &info);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_TRUE(info.converged);
  auto proba = model->PredictProba(test.X);
  auto pred = model->Predict(test.X);
  ASSERT_TRUE(proba.ok() && pred.ok());
  for (Eigen::Index i = 0; i < proba->rows(); ++i) {
    EXPECT_NEAR(proba->row(i).sum(), 1.0, 1e-12);
    Eigen::Index arg;
    proba->row(i).maxCoeff(&arg);
    EXPECT_EQ((*pred)[i], static_cast<int>(arg));
  }
  const double acc = *Accuracy(*model, test);
  EXPECT_GT(acc, 0.8);
  // Noise columns mostly dropped by the L1 term.
  auto stats = ComputeSparsityStats(model->weight);
  ASSERT_TRUE(stats.ok());
  EXPECT_LT(stats->nonzero_weights, 30);
  std::printf("fixed-lambda fit: test acc %.3f, nnz %d/30, epochs %d\n", acc,
              stats->nonzero_weights, info.epochs);
}

TEST(SparseLinearTest, DeterministicForASeed) {
  LabeledData train = MakeData(200, 5, 3, 3, 1.0, 4);
  SagaOptions opt;
  opt.max_epochs = 30;
  opt.batch_size = 32;
  opt.seed = 11;
  auto a = FitAtLambda(train, 3, 0.01, opt);
  auto b = FitAtLambda(train, 3, 0.01, opt);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(a->weight == b->weight && a->bias == b->bias);
  opt.seed = 12;
  auto c = FitAtLambda(train, 3, 0.01, opt);
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(a->weight == c->weight);
}

TEST(SparseLinearTest, LookbehindStopping) {
  LabeledData train = MakeData(300, 6, 3, 3, 1.0, 5);
  SagaOptions opt;
  opt.lookbehind = 3;
  opt.tol = 1e-6;
  opt.max_epochs = 5000;
  FitInfo info;
  auto m = FitAtLambda(train, 3, 0.02, opt, &info);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_TRUE(info.converged);
  EXPECT_LT(info.epochs, 5000);
  Eigen::MatrixXd Xs = *m->standardizer.Transform(train.X);
  EXPECT_LT(*OptimalityViolation(Xs, train.y, m->weight, m->bias, 0.02, opt.alpha), 5e-3);
}

TEST(SparseLinearTest, PathSparsityAndValidationSelection) {
  LabeledData train = MakeData(600, 12, 4, 5, 1.0, 6);
  LabeledData val = MakeData(300, 12, 4, 5, 1.0, 7);
  PathOptions opt;
  opt.num_lambdas = 25;
  opt.saga.max_epochs = 300;
  opt.saga.seed = 3;
  int callbacks = 0;
  opt.on_point = [&](const PathPoint&, int i, int total) {
    EXPECT_EQ(i, callbacks);
    EXPECT_EQ(total, 25);
    ++callbacks;
  };
  auto path = FitPath(train, 4, opt, &val);
  ASSERT_TRUE(path.ok()) << path.status();
  ASSERT_EQ(path->points.size(), 25u);
  EXPECT_EQ(callbacks, 25);
  EXPECT_NEAR(path->points.front().lambda, path->lambda_max, 1e-12 * path->lambda_max);
  EXPECT_NEAR(path->points.back().lambda, 1e-3 * path->lambda_max, 1e-12 * path->lambda_max);
  EXPECT_NEAR(path->points.front().learning_rate, 0.1, 1e-15);
  EXPECT_NEAR(path->points.back().learning_rate, 0.1 / 50, 1e-15);
  const double ratio = path->points[1].lambda / path->points[0].lambda;
  for (size_t i = 1; i < path->points.size(); ++i) {
    EXPECT_NEAR(path->points[i].lambda / path->points[i - 1].lambda, ratio, 1e-9);
  }
  // λ_max: everything zero.
  EXPECT_EQ(path->points.front().stats.nonzero_weights, 0);
  // Sparsity decreases (nnz grows) monotonically-ish along the path.
  int max_so_far = 0, drops = 0;
  std::printf("path (lambda, nnz, UC, val acc):");
  for (const PathPoint& p : path->points) {
    std::printf(" (%.4g, %d, %d, %.3f)", p.lambda, p.stats.nonzero_weights, p.stats.used_concepts,
                p.val_accuracy);
    if (p.stats.nonzero_weights < max_so_far - 2) ++drops;
    max_so_far = std::max(max_so_far, p.stats.nonzero_weights);
    EXPECT_TRUE(p.has_validation);
  }
  std::printf("\n");
  EXPECT_EQ(drops, 0);
  EXPECT_GE(path->points.back().stats.nonzero_weights, 30);
  EXPECT_GT(path->points.back().val_accuracy, path->points.front().val_accuracy + 0.2);

  auto sel = SelectSparsestWithinTolerance(*path, 0.06);
  ASSERT_TRUE(sel.ok()) << sel.status();
  ASSERT_LT(*sel, path->points.size());
  double best = 0;
  for (const PathPoint& p : path->points) best = std::max(best, p.val_accuracy);
  const PathPoint& chosen = path->points[*sel];
  EXPECT_GE(chosen.val_accuracy, best - 0.06 - 1e-12);
  for (const PathPoint& p : path->points) {
    if (p.val_accuracy >= best - 0.06) {
      EXPECT_GE(p.stats.nonzero_weights, chosen.stats.nonzero_weights);
    }
  }
  // Zero tolerance picks a best-accuracy point.
  EXPECT_DOUBLE_EQ(path->points[*SelectSparsestWithinTolerance(*path, 0.0)].val_accuracy, best);
  // The selected model predicts on raw inputs like the stored figures.
  SparseLinearModel model = path->ModelAt(*sel);
  EXPECT_NEAR(*Accuracy(model, val), chosen.val_accuracy, 1e-12);
}

TEST(SparseLinearTest, SelectionRulesOnAHandMadePath) {
  RegularizationPath path;
  auto add = [&](double lam, int nnz, double acc) {
    PathPoint p;
    p.lambda = lam;
    p.stats.nonzero_weights = nnz;
    p.has_validation = true;
    p.val_accuracy = acc;
    path.points.push_back(p);
  };
  add(1.0, 0, 0.30);
  add(0.5, 4, 0.80);
  add(0.25, 6, 0.86);  // best - 0.06 = 0.84 → sparsest admissible
  add(0.12, 6, 0.88);  // same nnz, higher accuracy → this one
  add(0.06, 12, 0.90);
  EXPECT_EQ(*SelectSparsestWithinTolerance(path, 0.06), 3u);
  EXPECT_EQ(*SelectSparsestWithinTolerance(path, 0.10), 1u);
  EXPECT_EQ(*SelectSparsestWithinTolerance(path, 0.0), 4u);
  path.points[2].has_validation = false;
  auto r = SelectSparsestWithinTolerance(path, 0.06);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_FALSE(SelectSparsestWithinTolerance(RegularizationPath{}, 0.06).ok());
}

TEST(SparsityStatsTest, HandComputedWithHistoryMapping) {
  // K = 3 classes, 2M = 4 features (M = 2): features 0,2 → concept 0; 1,3 → concept 1.
  Eigen::MatrixXd W(3, 4);
  W << 0.5, 0, 0, 0,      //
      0, 0, 1e-6, 0,      // below the 1e-5 threshold
      -0.2, 0, 0.3, 0;    //
  auto plain = ComputeSparsityStats(W);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->nonzero_weights, 3);
  EXPECT_EQ(plain->used_concepts, 2);  // features 0 and 2
  EXPECT_DOUBLE_EQ(plain->concepts_per_class, 1.0);
  auto hist = ComputeSparsityStats(W, 1e-5, 2);
  ASSERT_TRUE(hist.ok());
  EXPECT_EQ(hist->used_concepts, 1);   // both map to concept 0
  EXPECT_EQ(hist->nonzero_weights, 3);
  auto exact = ComputeSparsityStats(W, 0.0);
  EXPECT_EQ(exact->nonzero_weights, 4);
  EXPECT_FALSE(ComputeSparsityStats(W, 1e-5, 3).ok());  // 4 % 3 != 0
  EXPECT_FALSE(ComputeSparsityStats(Eigen::MatrixXd(0, 0)).ok());
}

TEST(SparseLinearTest, BadInputsAreRejected) {
  LabeledData d = MakeData(50, 4, 3, 2, 1.0, 8);
  SagaOptions opt;
  auto expect = [](const absl::Status& s, const std::string& fragment) {
    ASSERT_FALSE(s.ok()) << fragment;
    EXPECT_THAT(std::string(s.message()), HasSubstr(fragment));
  };
  {
    LabeledData b = d;
    b.y[5] = 3;
    expect(FitAtLambda(b, 3, 0.1, opt).status(), "label of row 5 is 3, not in [0, 3)");
    b.y.pop_back();
    expect(FitAtLambda(b, 3, 0.1, opt).status(), "49 labels for 50 rows");
  }
  {
    LabeledData b = d;
    b.X(2, 1) = std::numeric_limits<double>::infinity();
    expect(FitAtLambda(b, 3, 0.1, opt).status(), "training X(2,1)");
  }
  expect(FitAtLambda(d, 3, -1.0, opt).status(), "lambda");
  expect(FitAtLambda(d, 1, 0.1, opt).status(), "at least 2 classes");
  {
    SagaOptions o = opt;
    o.alpha = 1.5;
    expect(FitAtLambda(d, 3, 0.1, o).status(), "alpha");
    o = opt;
    o.batch_size = 0;
    expect(FitAtLambda(d, 3, 0.1, o).status(), "batch_size");
  }
  {
    LabeledData one{Eigen::MatrixXd::Zero(1, 4), {0}};
    expect(FitAtLambda(one, 2, 0.1, opt).status(), "at least 2 rows");
  }
  {
    LabeledData val = d;
    val.y[0] = 7;
    PathOptions po;
    po.num_lambdas = 2;
    expect(FitPath(d, 3, po, &val).status(), "validation set: label of row 0 is 7");
    po.concepts_per_frame = 3;
    expect(FitPath(d, 3, po).status(), "concepts_per_frame = 3");
  }
  {
    LabeledData flat{Eigen::MatrixXd::Ones(10, 3), std::vector<int>(10, 0)};
    flat.y[1] = 1;
    PathOptions po;
    po.num_lambdas = 2;
    auto r = FitPath(flat, 2, po);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  }
  auto model = FitAtLambda(d, 3, 0.1, opt);
  ASSERT_TRUE(model.ok());
  expect(model->Predict(Eigen::MatrixXd::Zero(2, 5)).status(), "5 columns");
}

}  // namespace
}  // namespace concepttree::linear
