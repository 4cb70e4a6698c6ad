// Compares the SAGA elastic-net solver with scikit-learn's
// LogisticRegression(penalty='elasticnet', solver='saga') at a fixed λ on the
// same standardised data. Shuffled minibatches make bit-equality impossible,
// so the test checks (tolerances stated here):
//   * the λ ↔ C mapping: sklearn's own objective / (C n) equals our mean
//     objective at sklearn's solution (1e-9 relative), and sklearn's solution
//     satisfies OUR optimality conditions (violation < 1e-4);
//   * training accuracy within 2 points;
//   * objective F within 1% relative (in practice ~1e-6);
//   * nonzero weights (|w| > 1e-5) within max(2, 5%) of sklearn's;
//   * our solution satisfies the optimality conditions (violation < 1e-3).
// python3-sklearn is required (scripts/setup.sh installs it): a missing
// interpreter or module FAILS the test with the reason, it never skips.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "common/linear/sparse_linear.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace concepttree::linear {
namespace {

// 600 x 20, 4 classes: class means on the first 8 columns, 11 noise columns,
// 1 constant column; columns rescaled / shifted so standardisation matters.
LabeledData MakeData(int n, uint64_t seed) {
  const int d = 20, k = 4;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::MatrixXd mu = Eigen::MatrixXd::Zero(k, d);
  for (int c = 0; c < k; ++c)
    for (int j = 0; j < 8; ++j) mu(c, j) = 0.8 * nd(rng);
  LabeledData data;
  data.X.resize(n, d);
  for (int i = 0; i < n; ++i) {
    const int c = static_cast<int>(rng() % k);
    data.y.push_back(c);
    for (int j = 0; j < d; ++j) {
      data.X(i, j) = (j == d - 1) ? 3.0 : (mu(c, j) + nd(rng)) * (1.0 + 0.5 * j) + 2.0 * j;
    }
  }
  return data;
}

std::string Env(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::string(v) : fallback;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Reference {
  Eigen::MatrixXd coef;
  Eigen::VectorXd intercept;
  double accuracy = 0, objective = 0, objective_sklearn_form = 0, C = 0;
  int nnz = 0, n_iter = 0;
  std::string version;
};

// Runs the sklearn script; fails the calling test with the reason on error.
void RunSklearn(const Eigen::MatrixXd& Xs, const std::vector<int>& y, double lambda,
                double alpha, const std::string& tag, Reference* ref) {
  const std::string dir = ::testing::TempDir() + "ct_sklearn_" + tag + "_" +
                          std::to_string(static_cast<long>(::getpid()));
  ASSERT_EQ(std::system(("mkdir -p '" + dir + "'").c_str()), 0);
  {
    std::FILE* fx = std::fopen((dir + "/X.csv").c_str(), "w");
    std::FILE* fy = std::fopen((dir + "/y.csv").c_str(), "w");
    ASSERT_NE(fx, nullptr);
    ASSERT_NE(fy, nullptr);
    for (Eigen::Index i = 0; i < Xs.rows(); ++i) {
      for (Eigen::Index j = 0; j < Xs.cols(); ++j) {
        std::fprintf(fx, j ? ",%.17g" : "%.17g", Xs(i, j));
      }
      std::fprintf(fx, "\n");
      std::fprintf(fy, "%d\n", y[i]);
    }
    std::fclose(fx);
    std::fclose(fy);
  }
  const std::string python = Env("CT_PYTHON", "/usr/bin/python3");
  const std::string script =
      Env("CT_SOURCE_DIR", CT_TEST_SOURCE_DIR) + "/tests/linear/sklearn_elasticnet.py";
  char args[128];
  std::snprintf(args, sizeof(args), " %.17g %.17g ", lambda, alpha);
  const std::string cmd = "'" + python + "' '" + script + "' '" + dir + "/X.csv' '" + dir +
                          "/y.csv'" + args + "'" + dir + "/out.json' 2> '" + dir + "/err.txt'";
  const int rc = std::system(cmd.c_str());
  ASSERT_EQ(rc, 0) << "sklearn reference failed (python3-sklearn is required, installed by "
                      "scripts/setup.sh): command `"
                   << cmd << "` exited with " << rc << "; stderr:\n"
                   << ReadFile(dir + "/err.txt");
  nlohmann::json j = nlohmann::json::parse(ReadFile(dir + "/out.json"));
  const auto& coef = j["coef"];
  ref->coef.resize(static_cast<Eigen::Index>(coef.size()),
                   static_cast<Eigen::Index>(coef[0].size()));
  for (size_t r = 0; r < coef.size(); ++r)
    for (size_t c = 0; c < coef[r].size(); ++c) ref->coef(r, c) = coef[r][c].get<double>();
  ref->intercept.resize(static_cast<Eigen::Index>(j["intercept"].size()));
  for (size_t r = 0; r < j["intercept"].size(); ++r) ref->intercept(r) = j["intercept"][r];
  ref->accuracy = j["accuracy"];
  ref->objective = j["objective_mean_form"];
  ref->objective_sklearn_form = j["objective_sklearn_form_over_Cn"];
  ref->nnz = j["nnz_1e-5"];
  ref->n_iter = j["n_iter"];
  ref->C = j["C"];
  ref->version = j["sklearn_version"];
  std::system(("rm -rf '" + dir + "'").c_str());
}

struct Case {
  double lambda, alpha;
};

class SklearnCompareTest : public ::testing::TestWithParam<Case> {};

TEST_P(SklearnCompareTest, MatchesSklearnSagaAtFixedLambda) {
  const Case cs = GetParam();
  LabeledData data = MakeData(600, 2024);
  auto st = Standardizer::Fit(data.X);
  ASSERT_TRUE(st.ok()) << st.status();
  Eigen::MatrixXd Xs = *st->Transform(data.X);

  Reference ref;
  char tag[64];
  std::snprintf(tag, sizeof(tag), "l%g_a%g", cs.lambda, cs.alpha);
  RunSklearn(Xs, data.y, cs.lambda, cs.alpha, tag, &ref);
  if (HasFatalFailure()) return;

  // The mapping C = 1/(n λ), l1_ratio = α.
  EXPECT_DOUBLE_EQ(ref.C, 1.0 / (600 * cs.lambda));
  EXPECT_NEAR(ref.objective_sklearn_form / ref.objective, 1.0, 1e-9);
  const double ref_obj_ours =
      *ElasticNetObjective(Xs, data.y, ref.coef, ref.intercept, cs.lambda, cs.alpha);
  EXPECT_NEAR(ref_obj_ours / ref.objective, 1.0, 1e-9);
  const double ref_kkt =
      *OptimalityViolation(Xs, data.y, ref.coef, ref.intercept, cs.lambda, cs.alpha);
  EXPECT_LT(ref_kkt, 1e-4) << "sklearn's solution is not optimal for our objective: the "
                              "lambda <-> C mapping is wrong";

  SagaOptions opt;
  opt.alpha = cs.alpha;
  opt.learning_rate = 0.1;
  opt.batch_size = 64;
  opt.max_epochs = 20000;
  opt.tol = 1e-8;
  opt.seed = 5;
  FitInfo info;
  auto model = FitAtLambda(data, 4, cs.lambda, opt, &info);
  ASSERT_TRUE(model.ok()) << model.status();
  const double acc = *Accuracy(*model, data);
  const double obj =
      *ElasticNetObjective(Xs, data.y, model->weight, model->bias, cs.lambda, cs.alpha);
  const double kkt =
      *OptimalityViolation(Xs, data.y, model->weight, model->bias, cs.lambda, cs.alpha);
  const SparsityStats stats = *ComputeSparsityStats(model->weight, 1e-5);
  const double coef_diff = (model->weight - ref.coef).cwiseAbs().maxCoeff();

  std::printf(
      "[sklearn %s] lambda=%g alpha=%g (C=%.6g): accuracy ours %.4f sklearn %.4f | objective "
      "ours %.8f sklearn %.8f (rel diff %.2e) | nnz ours %d sklearn %d (of %d) | max|dW| %.2e | "
      "KKT ours %.1e sklearn %.1e | epochs ours %d (converged %d) sklearn n_iter %d\n",
      ref.version.c_str(), cs.lambda, cs.alpha, ref.C, acc, ref.accuracy, obj, ref.objective,
      std::abs(obj - ref.objective) / ref.objective, stats.nonzero_weights, ref.nnz,
      static_cast<int>(ref.coef.size()), coef_diff, kkt, ref_kkt, info.epochs,
      info.converged ? 1 : 0, ref.n_iter);

  EXPECT_TRUE(info.converged) << "epochs " << info.epochs;
  EXPECT_NEAR(acc, ref.accuracy, 0.02);
  EXPECT_LE(std::abs(obj - ref.objective) / ref.objective, 0.01);
  EXPECT_LE(std::abs(stats.nonzero_weights - ref.nnz), std::max(2.0, 0.05 * ref.nnz));
  EXPECT_LT(kkt, 1e-3);
  // The constant column gets no weight.
  EXPECT_TRUE(model->weight.col(19).isZero(0.0));
}

std::string CaseName(const ::testing::TestParamInfo<Case>& info) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "lam%g_alpha%g", info.param.lambda, info.param.alpha);
  std::string name(buf);
  for (char& ch : name) {
    if (ch == '.') ch = 'p';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(Lambdas, SklearnCompareTest,
                         ::testing::Values(Case{0.02, 0.99}, Case{0.005, 0.5}, Case{0.05, 0.9}),
                         CaseName);

}  // namespace
}  // namespace concepttree::linear
