// PolicyEngine against an in-memory model source: the per-episode history c_{t-1} resolves
// aliased steps, episodes keep separate histories, a dry run changes nothing, the history
// map is bounded, and bad concept vectors are refused with the concept named.
#include "services/policy/policy_core.h"

#include <cmath>
#include <random>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;

// Heat-Bread in miniature: steps 2 and 4 show the same concepts and need different skills.
const std::vector<std::string> kConcepts = {"door_open", "bread_inside", "bread_on_plate"};
const std::vector<std::pair<std::vector<int>, std::string>> kSteps = {
    {{0, 0, 0}, "open(microwave)"}, {{1, 0, 0}, "move(bread, microwave)"}, {{1, 1, 0}, "close(microwave)"},
    {{0, 1, 0}, "open(microwave)"}, {{1, 1, 0}, "move(bread, plate)"},     {{1, 0, 1}, "close(microwave)"},
};

class Fixture {
 public:
  Fixture() {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0, 1), noise(0, 0.15);
    proj_.resize(16, 3);
    for (int i = 0; i < proj_.size(); ++i) proj_.data()[i] = g(rng);
    std::vector<pipeline::EpisodeData> eps;
    for (int e = 0; e < 3; ++e) {
      pipeline::EpisodeData ep;
      ep.episode_id = "train-" + std::to_string(e);
      for (const auto& [truth, skill] : kSteps) {
        pipeline::WindowData w;
        w.skill = skill;
        w.features.resize(10, 16);
        w.labels.resize(10, 3);
        for (int f = 0; f < 10; ++f) {
          for (int k = 0; k < 3; ++k) w.labels(f, k) = truth[k];
          w.features.row(f) = (proj_ * w.labels.row(f).transpose()).transpose();
          for (int i = 0; i < 16; ++i) w.features(f, i) += noise(rng);
        }
        ep.windows.push_back(std::move(w));
      }
      eps.push_back(std::move(ep));
    }
    pipeline::TrainOptions opt;
    opt.steps = 400;
    opt.learning_rate = 1e-2;
    opt.history = true;
    v1::EncoderInfo enc;
    enc.set_id("test");
    enc.set_version("1");
    enc.set_dim(16);
    auto mf = pipeline::TrainConceptTree(eps, kConcepts, "toy", enc, opt);
    EXPECT_TRUE(mf.ok()) << mf.status();
    model_.mutable_info()->set_model_version("toy-1");
    model_.mutable_info()->set_task("toy");
    *model_.mutable_model() = *mf;
    auto policy = pipeline::ConceptTreePolicy::Load(*mf);
    EXPECT_TRUE(policy.ok());
    // The learned concept values of each step's noiseless frame.
    for (const auto& [truth, skill] : kSteps) {
      Eigen::VectorXd t(3);
      for (int k = 0; k < 3; ++k) t(k) = truth[k];
      const Eigen::VectorXd h = proj_ * t;
      auto c = policy->Concepts(std::vector<float>(h.data(), h.data() + h.size()));
      EXPECT_TRUE(c.ok());
      concepts_.push_back(*c);
    }
  }
  class Source : public ModelSource {
   public:
    explicit Source(const v1::GetModelResponse* m) : m_(m) {}
    absl::StatusOr<v1::GetModelResponse> Fetch(const std::string& task, const std::string&) override {
      if (task != "toy") return absl::NotFoundError("task '" + task + "' has no active model");
      return *m_;
    }

   private:
    const v1::GetModelResponse* m_;
  };
  PolicyBackend Backend() {
    PolicyBackend b;
    b.models = &source_;
    b.put_decision = [this](const v1::Decision& d) {
      stored.push_back(d);
      return absl::OkStatus();
    };
    return b;
  }
  v1::PredictRequest Request(int step, const std::string& episode) const {
    v1::PredictRequest r;
    r.set_task("toy");
    r.set_episode_id(episode);
    r.set_step(step);
    for (int k = 0; k < 3; ++k) {
      r.mutable_concepts()->add_names(kConcepts[k]);
      r.mutable_concepts()->add_values(concepts_[step](k));
    }
    return r;
  }
  std::vector<v1::Decision> stored;
  // Another replica activated a new model for the task (the store now names it active).
  void ActivateNewVersion(const std::string& version) { model_.mutable_info()->set_model_version(version); }

 private:
  Eigen::MatrixXd proj_;
  v1::GetModelResponse model_;
  Source source_{&model_};
  std::vector<Eigen::VectorXd> concepts_;
};

std::vector<double> Values(const v1::ConceptVector& v) { return {v.values().begin(), v.values().end()}; }

TEST(PolicyEngine, EpisodeHistoryResolvesAliasedSteps) {
  Fixture fx;
  PolicyEngine engine(fx.Backend());
  for (int t = 0; t < static_cast<int>(kSteps.size()); ++t) {
    auto d = engine.Predict(fx.Request(t, "ep-a"));
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ(d->skill(), kSteps[t].second) << "step " << t;
    if (t == 0) {
      EXPECT_EQ(Values(d->previous_concepts()), Values(d->concepts())) << "first step: c_{t-1} = c_t";
    } else {
      EXPECT_EQ(Values(d->previous_concepts()), Values(fx.stored[t - 1].concepts())) << "step " << t;
    }
  }
  EXPECT_EQ(fx.stored.size(), kSteps.size());
}

TEST(PolicyEngine, RefreshActiveSwapsInAModelActivatedElsewhereAndOnlyThen) {
  Fixture fx;
  fx.ActivateNewVersion("toy-1");
  PolicyEngine engine(fx.Backend());
  EXPECT_TRUE(engine.RefreshActive().swapped.empty()) << "nothing loaded yet: nothing to refresh";
  auto d = engine.Predict(fx.Request(0, "ep"));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->model_version(), "toy-1");
  RefreshResult same = engine.RefreshActive();
  EXPECT_TRUE(same.error.ok()) << same.error;
  EXPECT_TRUE(same.swapped.empty()) << "the active model did not change";

  fx.ActivateNewVersion("toy-2");  // activated through another replica
  RefreshResult r = engine.RefreshActive();
  EXPECT_TRUE(r.error.ok()) << r.error;
  EXPECT_THAT(r.swapped, ::testing::ElementsAre("toy: toy-1 -> toy-2"));
  d = engine.Predict(fx.Request(1, "ep"));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->model_version(), "toy-2");
}

TEST(PolicyEngine, EpisodesKeepSeparateHistoriesAndADryRunChangesNothing) {
  Fixture fx;
  PolicyEngine engine(fx.Backend());
  // Episode a reaches step 3 (door closed, bread inside); b is at step 1.
  for (int t = 0; t <= 3; ++t) ASSERT_TRUE(engine.Predict(fx.Request(t, "ep-a")).ok());
  for (int t = 0; t <= 1; ++t) ASSERT_TRUE(engine.Predict(fx.Request(t, "ep-b")).ok());
  const size_t stored_before = fx.stored.size();
  // A dry run on episode a with an unrelated scene: not stored, and a's history stays step 3.
  v1::PredictRequest dry = fx.Request(0, "ep-a");
  dry.set_dry_run(true);
  ASSERT_TRUE(engine.Predict(dry).ok());
  EXPECT_EQ(fx.stored.size(), stored_before) << "a dry run is not stored";
  // Step 4 of a (after step 3) and step 2 of b (after step 1) show the same concepts.
  auto a4 = engine.Predict(fx.Request(4, "ep-a"));
  auto b2 = engine.Predict(fx.Request(2, "ep-b"));
  ASSERT_TRUE(a4.ok() && b2.ok());
  EXPECT_EQ(Values(a4->concepts()), Values(b2->concepts()));
  EXPECT_EQ(a4->skill(), "move(bread, plate)") << "history of a, not of the dry run";
  EXPECT_EQ(b2->skill(), "close(microwave)");
  EXPECT_EQ(engine.episode_histories(), 2u);
  engine.ResetEpisode("ep-a");
  EXPECT_EQ(engine.episode_histories(), 1u);
}

TEST(PolicyEngine, HistoryMemoryIsBounded) {
  Fixture fx;
  PolicyBackend b = fx.Backend();
  b.put_decision = [](const v1::Decision&) { return absl::OkStatus(); };
  PolicyEngine engine(b);
  const size_t n = PolicyEngine::kMaxEpisodeHistories + 25;
  for (size_t i = 0; i < n; ++i) ASSERT_TRUE(engine.Predict(fx.Request(1, "ep-" + std::to_string(i))).ok());
  EXPECT_EQ(engine.episode_histories(), PolicyEngine::kMaxEpisodeHistories);
  // The newest episode keeps its history; the oldest starts again from c_{t-1} = c_t.
  auto newest = engine.Predict(fx.Request(2, "ep-" + std::to_string(n - 1)));
  auto oldest = engine.Predict(fx.Request(2, "ep-0"));
  ASSERT_TRUE(newest.ok() && oldest.ok());
  EXPECT_NE(Values(newest->previous_concepts()), Values(newest->concepts()));
  EXPECT_EQ(Values(oldest->previous_concepts()), Values(oldest->concepts()));
}

TEST(PolicyEngine, BadConceptVectorsNameTheProblem) {
  Fixture fx;
  PolicyEngine engine(fx.Backend());
  v1::PredictRequest r = fx.Request(0, "");
  r.mutable_concepts()->set_names(1, "bread_in_the_oven");
  EXPECT_THAT(engine.Predict(r).status().message(), HasSubstr("concept 'bread_in_the_oven' is not in the model's set"));
  r = fx.Request(0, "");
  r.mutable_concepts()->set_values(2, std::nan(""));
  EXPECT_THAT(engine.Predict(r).status().message(), HasSubstr("concept 'bread_on_plate' is not a finite number"));
  r = fx.Request(0, "");
  r.mutable_concepts()->clear_names();
  r.mutable_concepts()->add_values(0.5);
  EXPECT_THAT(engine.Predict(r).status().message(), HasSubstr("has 4 values; the model has 3 concepts"));
  r = fx.Request(0, "");
  r.mutable_frame()->set_frame_id(7);
  EXPECT_EQ(engine.Predict(r).status().code(), absl::StatusCode::kInvalidArgument) << "concepts and a frame";
  r = fx.Request(0, "");
  r.set_task("cola");
  EXPECT_EQ(engine.Predict(r).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(fx.stored.empty()) << "nothing refused is stored";
}

}  // namespace
}  // namespace concepttree::services
