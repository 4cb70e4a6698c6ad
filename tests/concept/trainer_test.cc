#include "common/concept/trainer.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::concept_layer {
namespace {

using ::testing::HasSubstr;

// Concepts are thresholded linear functions of h plus noise in the projection:
// y_k = 1[u_k·h + t_k + 0.05 ε > 0] (‖u_k‖ = 1); skills depend on the concepts.
// margin > 0 redraws h until every |u_k·h + t_k| >= margin (separable data).
struct Synthetic {
  Eigen::MatrixXd H, Y;
  std::vector<int> skills;
};

Synthetic MakeSynthetic(int n, int d, int m, int k, uint64_t data_seed, uint64_t truth_seed,
                        double margin = 0.0) {
  std::mt19937_64 truth(truth_seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::MatrixXd U(m, d);
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i < d; ++i) U(j, i) = nd(truth);
    U.row(j).normalize();
  }
  Eigen::VectorXd t(m);
  for (int j = 0; j < m; ++j) t(j) = 0.3 * nd(truth);

  std::mt19937_64 rng(data_seed);
  Synthetic s;
  s.H.resize(n, d);
  for (int r = 0; r < n; ++r) {
    bool inside_margin = true;
    while (inside_margin) {
      for (int c = 0; c < d; ++c) s.H(r, c) = nd(rng);
      inside_margin = false;
      for (int j = 0; j < m; ++j) {
        if (std::abs(U.row(j).dot(s.H.row(r)) + t(j)) < margin) inside_margin = true;
      }
    }
  }
  s.Y.resize(n, m);
  for (int r = 0; r < n; ++r) {
    int code = 0;
    for (int j = 0; j < m; ++j) {
      const double v = U.row(j).dot(s.H.row(r)) + t(j) + 0.05 * nd(rng);
      s.Y(r, j) = v > 0 ? 1.0 : 0.0;
      code += (v > 0 ? 1 : 0) << (j % 3);
    }
    s.skills.push_back(code % k);
  }
  return s;
}

TEST(ConceptTrainerTest, LearnsSeparableConceptsOnHeldOutData) {
  const int d = 32, m = 6, k = 4;
  // Same concept definitions (truth_seed), independent samples, margin 0.2.
  Synthetic train = MakeSynthetic(2000, d, m, k, /*data_seed=*/11, /*truth_seed=*/99, 0.2);
  Synthetic test = MakeSynthetic(1000, d, m, k, /*data_seed=*/12, /*truth_seed=*/99, 0.2);
  TrainOptions opt;  // paper defaults: lr 1e-3, batch 512, 1000 steps
  opt.lambda = 0.1;
  opt.seed = 3;
  auto r = Train(train.H, train.Y, train.skills, opt);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->steps, 1000);
  auto acc = ConceptAccuracy(r->layer, test.H, test.Y);
  ASSERT_TRUE(acc.ok()) << acc.status();
  for (int j = 0; j < m; ++j) {
    EXPECT_GE((*acc)(j), 0.95) << "concept " << j;
  }
  std::printf("held-out concept accuracy: min %.4f mean %.4f; final train loss %.4f (bce %.4f ce %.4f)\n",
              acc->minCoeff(), acc->mean(), r->final_full.loss, r->final_full.bce,
              r->final_full.ce);
}

TEST(ConceptTrainerTest, DeterministicForAFixedSeed) {
  Synthetic s = MakeSynthetic(700, 16, 5, 3, 1, 2);
  TrainOptions opt;
  opt.steps = 60;
  opt.batch_size = 128;
  opt.seed = 42;
  auto a = Train(s.H, s.Y, s.skills, opt);
  auto b = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(a->layer.W == b->layer.W);
  EXPECT_TRUE(a->layer.p == b->layer.p && a->layer.q == b->layer.q);
  EXPECT_TRUE(a->head.A == b->head.A && a->head.b == b->head.b);
  opt.seed = 43;
  auto c = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(a->layer.W == c->layer.W);
}

TEST(ConceptTrainerTest, LambdaZeroIsPureBce) {
  Synthetic s = MakeSynthetic(600, 12, 4, 3, 5, 6);
  TrainOptions opt;
  opt.lambda = 0.0;
  opt.steps = 80;
  opt.batch_size = 100;
  opt.seed = 9;
  auto with_head = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(with_head.ok()) << with_head.status();

  TrainOptions other_head = opt;
  other_head.initial_head = InitialHead(4, 3, /*seed=*/12345);
  other_head.initial_head->A *= 5.0;
  auto with_other_head = Train(s.H, s.Y, s.skills, other_head);
  ASSERT_TRUE(with_other_head.ok()) << with_other_head.status();

  auto no_skills = Train(s.H, s.Y, {}, opt);
  ASSERT_TRUE(no_skills.ok()) << no_skills.status();

  for (const auto* r : {&*with_other_head, &*no_skills}) {
    EXPECT_TRUE(r->layer.W == with_head->layer.W);
    EXPECT_TRUE(r->layer.p == with_head->layer.p);
    EXPECT_TRUE(r->layer.q == with_head->layer.q);
  }
  // The head does not move when lambda = 0.
  EXPECT_TRUE(with_other_head->head.A == other_head.initial_head->A);
  // lambda > 0 changes the W trajectory.
  opt.lambda = 0.5;
  auto skill_aware = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(skill_aware.ok());
  EXPECT_FALSE(skill_aware->layer.W == with_head->layer.W);
}

TEST(ConceptTrainerTest, ProgressAndCancel) {
  Synthetic s = MakeSynthetic(300, 8, 3, 2, 7, 8);
  TrainOptions opt;
  opt.steps = 50;
  opt.progress_every = 10;
  std::vector<TrainProgress> seen;
  opt.on_progress = [&](const TrainProgress& p) { seen.push_back(p); };
  auto r = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(seen.size(), 5u);
  EXPECT_EQ(seen.front().step, 10);
  EXPECT_EQ(seen.back().step, 50);
  EXPECT_EQ(seen.back().total_steps, 50);
  for (const auto& p : seen) {
    EXPECT_TRUE(std::isfinite(p.loss));
    EXPECT_NEAR(p.loss, p.bce + opt.lambda * p.ce, 1e-12);
  }

  std::atomic<bool> cancel{false};
  opt.cancel = &cancel;
  opt.progress_every = 1;
  opt.on_progress = [&](const TrainProgress& p) {
    if (p.step == 20) cancel.store(true);
  };
  auto c = Train(s.H, s.Y, s.skills, opt);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(std::string(c.status().message()), HasSubstr("after step 20 of 50"));
}

TEST(ConceptTrainerTest, LossDecreases) {
  Synthetic s = MakeSynthetic(1000, 16, 4, 3, 21, 22);
  TrainOptions opt;
  opt.steps = 0;
  auto r0 = Train(s.H, s.Y, s.skills, opt);
  opt.steps = 300;
  auto r1 = Train(s.H, s.Y, s.skills, opt);
  ASSERT_TRUE(r0.ok() && r1.ok());
  EXPECT_LT(r1->final_full.loss, 0.7 * r0->final_full.loss);
}

TEST(ConceptTrainerTest, BadInputsAreRejected) {
  Synthetic s = MakeSynthetic(50, 4, 2, 2, 1, 1);
  TrainOptions opt;
  opt.steps = 3;
  auto expect = [&](const absl::StatusOr<TrainResult>& r, const std::string& fragment) {
    ASSERT_FALSE(r.ok()) << fragment;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(fragment));
  };
  {
    TrainOptions o = opt;
    o.learning_rate = 0;
    expect(Train(s.H, s.Y, s.skills, o), "learning_rate");
    o = opt;
    o.batch_size = 0;
    expect(Train(s.H, s.Y, s.skills, o), "batch_size");
    o = opt;
    o.beta2 = 1.0;
    expect(Train(s.H, s.Y, s.skills, o), "betas");
  }
  expect(Train(Eigen::MatrixXd(0, 4), Eigen::MatrixXd(0, 2), {}, opt), "no training samples");
  expect(Train(s.H, Eigen::MatrixXd::Zero(49, 2), s.skills, opt), "concept labels are 49x2");
  {
    Eigen::MatrixXd Y = s.Y;
    Y(3, 1) = 2.0;
    expect(Train(s.H, Y, s.skills, opt), "(sample 3, concept 1) = 2");
  }
  {
    TrainOptions o = opt;
    o.num_skills = 2;
    std::vector<int> sk = s.skills;
    sk[7] = 2;
    expect(Train(s.H, s.Y, sk, o), "skill label of sample 7 is 2, not in [0, 2)");
  }
  {
    TrainOptions o = opt;
    o.initial_layer = InitialLayer(5, 2, 0);
    expect(Train(s.H, s.Y, s.skills, o), "initial_layer");
  }
  {
    Eigen::MatrixXd H = s.H;
    H(0, 0) = std::nan("");
    expect(Train(H, s.Y, s.skills, opt), "not finite");
  }
  expect(Train(s.H, s.Y, {}, opt), "required when lambda > 0");
}

}  // namespace
}  // namespace concepttree::concept_layer
