#include "common/pipeline/concept_tree.h"

#include <cstdio>
#include <random>

#include "common/model/model_file.h"
#include "common/pipeline/training_data.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::pipeline {
namespace {

using ::testing::HasSubstr;

// A toy task with temporal aliasing: steps 1 and 3 look alike (same concepts) and only
// the previous step tells them apart, as Heat-Bread's close(microwave) steps.
struct Toy {
  std::vector<std::string> concepts = {"door_open", "bread_inside", "bread_on_plate"};
  // Per step: ground-truth concept vector and the expert skill.
  std::vector<std::pair<std::vector<int>, std::string>> steps = {
      {{0, 0, 0}, "open(microwave)"},
      {{1, 0, 0}, "move(bread, microwave)"},
      {{1, 1, 0}, "close(microwave)"},
      {{0, 1, 0}, "open(microwave)"},
      {{1, 1, 0}, "move(bread, plate)"},
      {{1, 0, 1}, "close(microwave)"},
  };
  Eigen::MatrixXd proj;  // d x M: features = proj * truth + noise
  Toy() {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0, 1);
    proj.resize(32, 3);
    for (int i = 0; i < proj.size(); ++i) proj.data()[i] = g(rng);
  }
  Eigen::VectorXd Features(const std::vector<int>& truth, std::mt19937_64& rng) const {
    std::normal_distribution<double> g(0, 0.15);
    Eigen::VectorXd t(3);
    for (int k = 0; k < 3; ++k) t(k) = truth[k];
    Eigen::VectorXd h = proj * t;
    for (int i = 0; i < h.size(); ++i) h(i) += g(rng);
    return h;
  }
  EpisodeData Episode(uint64_t seed, int frames) const {
    std::mt19937_64 rng(seed);
    EpisodeData ep;
    ep.episode_id = "ep" + std::to_string(seed);
    for (const auto& [truth, skill] : steps) {
      WindowData w;
      w.skill = skill;
      w.features.resize(frames, proj.rows());
      w.labels.resize(frames, 3);
      for (int f = 0; f < frames; ++f) {
        w.features.row(f) = Features(truth, rng).transpose();
        for (int k = 0; k < 3; ++k) w.labels(f, k) = truth[k];
      }
      ep.windows.push_back(std::move(w));
    }
    return ep;
  }
};

v1::EncoderInfo TestEncoder() {
  v1::EncoderInfo e;
  e.set_id("test");
  e.set_version("1");
  e.set_dim(32);
  return e;
}

TEST(ConceptTree, HistoryResolvesAliasedStepsAndRoundTrips) {
  Toy toy;
  std::vector<EpisodeData> eps = {toy.Episode(1, 10), toy.Episode(2, 10), toy.Episode(3, 10)};
  TrainOptions opt;
  opt.steps = 400;
  opt.learning_rate = 1e-2;
  opt.history = true;
  int progress_calls = 0;
  opt.on_progress = [&](const TrainStage&) { ++progress_calls; };
  auto mf = TrainConceptTree(eps, toy.concepts, "toy", TestEncoder(), opt);
  ASSERT_TRUE(mf.ok()) << mf.status();
  EXPECT_GT(progress_calls, 3);
  EXPECT_TRUE(mf->history());
  EXPECT_EQ(mf->tree().feature_names(0), "prev_door_open");
  // Through the file format and back.
  auto back = model::ParseModelFile(model::SerializeModelFile(*mf));
  ASSERT_TRUE(back.ok()) << back.status();
  auto policy = ConceptTreePolicy::Load(*back);
  ASSERT_TRUE(policy.ok()) << policy.status();

  std::mt19937_64 rng(99);
  int correct = 0, total = 0;
  Eigen::VectorXd prev;
  for (size_t t = 0; t < toy.steps.size(); ++t) {
    Eigen::VectorXd h = toy.Features(toy.steps[t].first, rng);
    std::vector<float> hf(h.data(), h.data() + h.size());
    auto c = policy->Concepts(hf);
    ASSERT_TRUE(c.ok());
    auto d = policy->Decide(*c, t == 0 ? nullptr : &prev);
    ASSERT_TRUE(d.ok()) << d.status();
    correct += d->skill == toy.steps[t].second;
    ++total;
    if (t == 0) {
      // First step: c_t copied as history.
      for (int k = 0; k < 3; ++k) EXPECT_EQ(d->input[k], d->input[3 + k]);
    }
    for (const auto& s : d->steps) EXPECT_FALSE(s.concept_name.empty());
    prev = *c;
  }
  EXPECT_EQ(correct, total) << "the history tree must separate the aliased steps";
  EXPECT_EQ(policy->FeatureIndex("door_open", true), 0);
  EXPECT_EQ(policy->FeatureIndex("door_open", false), 3);
}

TEST(ConceptTree, ScoreOnDecisionFramesJudgesEveryStepOnItsFirstFrame) {
  Toy toy;
  TrainOptions opt;
  opt.steps = 400;
  opt.learning_rate = 1e-2;
  opt.history = true;
  auto mf = TrainConceptTree({toy.Episode(1, 10), toy.Episode(2, 10), toy.Episode(3, 10)}, toy.concepts, "toy",
                             TestEncoder(), opt);
  ASSERT_TRUE(mf.ok()) << mf.status();
  auto policy = ConceptTreePolicy::Load(*mf);
  ASSERT_TRUE(policy.ok()) << policy.status();
  auto score = ScoreOnDecisionFrames(*policy, {toy.Episode(4, 3), toy.Episode(5, 3)});
  ASSERT_TRUE(score.ok()) << score.status();
  EXPECT_EQ(score->episodes, 2);
  EXPECT_DOUBLE_EQ(score->completion_rate, 1.0);
  EXPECT_DOUBLE_EQ(score->step_accuracy, 1.0);

  // An episode whose second step expects a skill the tree never saw: its prefix stops there.
  EpisodeData odd = toy.Episode(6, 3);
  odd.windows[1].skill = "wave(hand)";
  score = ScoreOnDecisionFrames(*policy, {odd});
  ASSERT_TRUE(score.ok()) << score.status();
  EXPECT_NEAR(score->completion_rate, 1.0 / 6.0, 1e-12);
  EXPECT_NEAR(score->step_accuracy, 5.0 / 6.0, 1e-12);

  EXPECT_FALSE(ScoreOnDecisionFrames(*policy, {}).ok());
  EpisodeData empty = toy.Episode(7, 3);
  empty.windows[2].features.resize(0, 32);
  EXPECT_THAT(ScoreOnDecisionFrames(*policy, {empty}).status().message(), HasSubstr("step 2 has no frames"));
}

TEST(ConceptTree, WithoutHistoryAliasedStepsCollide) {
  Toy toy;
  std::vector<EpisodeData> eps = {toy.Episode(1, 10), toy.Episode(2, 10)};
  TrainOptions opt;
  opt.steps = 300;
  opt.learning_rate = 1e-2;
  opt.history = false;
  auto mf = TrainConceptTree(eps, toy.concepts, "toy", TestEncoder(), opt);
  ASSERT_TRUE(mf.ok()) << mf.status();
  auto policy = ConceptTreePolicy::Load(*mf);
  ASSERT_TRUE(policy.ok());
  // Steps 2 and 4 (0-based) share the concept vector {1,1,0} but need different skills. The
  // tree without history can only split them on the noise of the concept values, so on fresh
  // frames it is right about as often as a coin (the history tree above is always right),
  // while the steps that do not alias stay right.
  std::mt19937_64 rng(5);
  int aliased_right = 0, other_right = 0;
  constexpr int kReps = 40;
  for (int rep = 0; rep < kReps; ++rep) {
    for (size_t step = 0; step < toy.steps.size(); ++step) {
      const Eigen::VectorXd h = toy.Features(toy.steps[step].first, rng);
      auto c = policy->Concepts(std::vector<float>(h.data(), h.data() + h.size()));
      ASSERT_TRUE(c.ok()) << c.status();
      auto d = policy->Decide(*c, nullptr);
      ASSERT_TRUE(d.ok()) << d.status();
      const bool right = d->skill == toy.steps[step].second;
      (step == 2 || step == 4 ? aliased_right : other_right) += right;
    }
  }
  EXPECT_LE(aliased_right, 0.75 * 2 * kReps) << "without history the aliased steps cannot be told apart";
  EXPECT_GE(aliased_right, 0.25 * 2 * kReps) << "one of the two aliased skills is still chosen";
  EXPECT_GE(other_right, 0.95 * 4 * kReps) << "the steps that do not alias are read right";
  std::printf("without history: aliased steps right %d of %d, others %d of %d\n", aliased_right, 2 * kReps,
              other_right, 4 * kReps);
}

TEST(ConceptTree, RejectsBadInput) {
  Toy toy;
  EpisodeData ep = toy.Episode(1, 4);
  ep.windows[2].labels.resize(4, 2);
  auto mf = TrainConceptTree({ep}, toy.concepts, "toy", {}, {});
  ASSERT_FALSE(mf.ok());
  EXPECT_THAT(mf.status().message(), HasSubstr("step 2: labels are 4 x 2, expected 4 x 3"));
  EXPECT_FALSE(TrainConceptTree({}, toy.concepts, "toy", {}, {}).ok());
}

TEST(ConceptTree, CancelStopsTraining) {
  Toy toy;
  std::atomic<bool> cancel{true};
  TrainOptions opt;
  opt.cancel = &cancel;
  auto mf = TrainConceptTree({toy.Episode(1, 4)}, toy.concepts, "toy", {}, opt);
  EXPECT_EQ(mf.status().code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace concepttree::pipeline
