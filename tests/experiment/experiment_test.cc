// Unit tests of the experiment runner's pieces: data collection against the simulator's own
// episodes, the methods against the product pipeline, the protocol's bookkeeping, and the
// writers on a tiny end-to-end run.
#include <cmath>
#include <filesystem>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "common/encoder/encoder.h"
#include "common/experiment/data.h"
#include "common/experiment/experiment.h"
#include "common/experiment/methods.h"
#include "common/experiment/paper.h"
#include "common/experiment/progress.h"
#include "common/model/model_file.h"
#include "common/pipeline/concept_tree.h"
#include "common/sim/episode.h"
#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::experiment {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

class ExperimentData : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto enc = encoder::CreateEncoder({});
    ASSERT_TRUE(enc.ok()) << enc.status();
    encoder_ = std::move(*enc).release();
    DataOptions o;
    o.train_episodes = 2;
    o.test_episodes = 2;
    o.frame_stride = 10;
    o.threads = 2;
    auto d = CollectTaskData(sim::GetTask("heat-bread"), *encoder_, o);
    ASSERT_TRUE(d.ok()) << d.status();
    data_ = new TaskData(std::move(*d));
  }
  static void TearDownTestSuite() {
    delete data_;
    delete encoder_;
  }
  static const TaskData& data() { return *data_; }
  static const encoder::Encoder& enc() { return *encoder_; }

 private:
  static TaskData* data_;
  static encoder::Encoder* encoder_;
};
TaskData* ExperimentData::data_ = nullptr;
encoder::Encoder* ExperimentData::encoder_ = nullptr;

TEST(KeptFrames, StrideKeepsFrameZero) {
  EXPECT_THAT(KeptFrames(10, 3), ElementsAre(0, 3, 6, 9));
  EXPECT_EQ(KeptFrames(50, 1).size(), 50u);
  EXPECT_THAT(KeptFrames(50, 50), ElementsAre(0));
  EXPECT_EQ(FramesToEncode(sim::GetTask("coffee"), DataOptions{}), 5 * 11 * 50 + 5 * 11);
  DataOptions first15;
  first15.window_frames = 15;
  first15.frame_stride = 5;
  EXPECT_EQ(FramesToEncode(sim::GetTask("coffee"), first15), 5 * 11 * 3 + 5 * 11) << "frames 0, 5, 10";
}

TEST(CollectTaskData, RefusesABadWindowLength) {
  auto enc = encoder::CreateEncoder({});
  ASSERT_TRUE(enc.ok());
  for (int bad : {0, 51}) {
    DataOptions o;
    o.window_frames = bad;
    auto d = CollectTaskData(sim::GetTask("heat-bread"), **enc, o);
    EXPECT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(d.status().message(), HasSubstr("window frames must be in [1, 50]"));
  }
}

TEST_F(ExperimentData, ShapesAndBookkeeping) {
  const TaskData& d = data();
  const auto& t = sim::GetTask("heat-bread");
  EXPECT_EQ(d.frames_per_window, 5);
  EXPECT_EQ(d.num_train_frames(), 2 * t.num_steps() * 5);
  EXPECT_EQ(d.num_test_steps(), 2 * t.num_steps());
  EXPECT_EQ(d.train_labels.cols(), t.num_concepts());
  EXPECT_EQ(d.feature_dim, 512);
  EXPECT_TRUE(std::is_sorted(d.classes.begin(), d.classes.end()));
  EXPECT_EQ(d.classes.size(), 5u);
  ASSERT_EQ(d.train.size(), 2u);
  for (const auto& ep : d.train)
    for (const auto& w : ep.windows) EXPECT_EQ(d.classes[w.skill_class], w.skill);
  for (const auto& ep : d.test)
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      EXPECT_EQ(ep.steps[k].expected, t.expert_sequence[k]);
      EXPECT_EQ(d.classes[ep.steps[k].expected_class], ep.steps[k].expected);
    }
  EXPECT_TRUE(d.train_features.allFinite());
  EXPECT_TRUE(d.test_features.allFinite());
}

// The frames we draw are the frames GenerateEpisode draws (same pose, same frame key), and the
// labels / similarities are the episode's.
TEST_F(ExperimentData, MatchesGenerateEpisode) {
  const TaskData& d = data();
  auto ep = sim::GenerateEpisode("heat-bread", sim::Split::kTrain, d.train[1].sim_seed);
  ASSERT_TRUE(ep.ok()) << ep.status();
  for (int step : {0, 3, 6}) {
    const WindowRef& w = d.train[1].windows[step];
    for (int i : {0, 2, 4}) {
      const int f = i * 10;
      auto h = enc().Encode(ep->windows[step].frames[f]);
      ASSERT_TRUE(h.ok());
      for (int j = 0; j < 512; ++j) ASSERT_EQ(d.train_features(w.row_begin + i, j), h->values[j]) << step << " " << f;
      for (int k = 0; k < d.num_concepts(); ++k) {
        EXPECT_EQ(d.train_labels(w.row_begin + i, k), ep->windows[step].labels[f][k]);
        EXPECT_EQ(d.train_similarity(w.row_begin + i, k), ep->windows[step].similarity[f][k]);
      }
    }
  }
  auto test = sim::GenerateEpisode("heat-bread", sim::Split::kTest, d.test[0].sim_seed);
  ASSERT_TRUE(test.ok());
  for (int step : {0, 4}) {
    auto h = enc().Encode(test->windows[step].frames[0]);
    ASSERT_TRUE(h.ok());
    const TestStep& st = d.test[0].steps[step];
    for (int j = 0; j < 512; ++j) ASSERT_EQ(d.test_features(st.row, j), h->values[j]);
    EXPECT_EQ(st.truth, test->windows[step].truth[0].value);
  }
}

TEST(SimilarityTargets, StandardisedSigmoid) {
  Eigen::MatrixXd s(4, 2);
  s << 0.20, 0.3, 0.22, 0.3, 0.24, 0.3, 0.26, 0.3;
  const Eigen::MatrixXd t = SimilarityTargets(s);
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(t(i, 1), 0.5);
  for (int i = 1; i < 4; ++i) EXPECT_GT(t(i, 0), t(i - 1, 0));
  EXPECT_NEAR(t(0, 0) + t(3, 0), 1.0, 1e-12);  // symmetric around the mean
  EXPECT_GT(t.minCoeff(), 0.0);
  EXPECT_LT(t.maxCoeff(), 1.0);
}

TEST_F(ExperimentData, TestInputsCopyTheFirstStep) {
  const TaskData& d = data();
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(d.num_test_steps(), 3);
  const Eigen::MatrixXd in = TestInputs(d, x, true);
  ASSERT_EQ(in.cols(), 6);
  for (const auto& ep : d.test)
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      const int row = ep.steps[k].row;
      const int prev = k == 0 ? row : ep.steps[k - 1].row;
      EXPECT_EQ(in.row(row).head(3), x.row(prev));
      EXPECT_EQ(in.row(row).tail(3), x.row(row));
    }
  EXPECT_EQ(TestInputs(d, x, false), x);
}

TEST_F(ExperimentData, LinearRowsAreTheCartesianProduct) {
  const TaskData& d = data();
  const Eigen::MatrixXd x = d.train_labels;
  const linear::LabeledData flat = LinearRows(d, x, false, {}, 0, 0);
  EXPECT_EQ(flat.X.rows(), d.num_train_frames());
  const linear::LabeledData hist = LinearRows(d, x, true, {}, 0, 0);
  EXPECT_EQ(hist.X.rows(), 2 * 7 * 5 * 5);
  EXPECT_EQ(hist.X.cols(), 2 * d.num_concepts());
  const linear::LabeledData one = LinearRows(d, x, true, {1}, 0, 0);
  EXPECT_EQ(one.X.rows(), 7 * 25);
  const linear::LabeledData sub = LinearRows(d, x, true, {}, 100, 3);
  EXPECT_EQ(sub.X.rows(), 100);
  EXPECT_EQ(LinearRows(d, x, true, {}, 100, 3).X, sub.X);  // deterministic in the seed
  // The same row count as the tree's history rows.
  auto rows = BuildTreeRows(d, x, true);
  ASSERT_TRUE(rows.ok());
  EXPECT_EQ(rows->rows.num_rows(), hist.X.rows());
}

TEST_F(ExperimentData, EvaluateFollowsTheProtocol) {
  const TaskData& d = data();
  std::vector<int> pred(d.num_test_steps());
  for (const auto& ep : d.test)
    for (const auto& st : ep.steps) pred[st.row] = st.expected_class;
  auto all = Evaluate(d, pred);
  ASSERT_TRUE(all.ok());
  EXPECT_DOUBLE_EQ(all->cr, 1.0);
  EXPECT_DOUBLE_EQ(all->step_accuracy, 1.0);
  // Episode 0 wrong at step 3 (0-based 2): CR 2/7; later steps still count for step accuracy.
  const auto& st = d.test[0].steps[2];
  pred[st.row] = (st.expected_class + 1) % static_cast<int>(d.classes.size());
  auto one = Evaluate(d, pred);
  ASSERT_TRUE(one.ok());
  EXPECT_NEAR(one->cr, (2.0 / 7 + 1.0) / 2, 1e-12);
  EXPECT_NEAR(one->step_accuracy, 13.0 / 14, 1e-12);
  EXPECT_FALSE(Evaluate(d, {1, 2}).ok());
}

// The experiment's training frames as the pipeline takes them.
std::vector<pipeline::EpisodeData> PipelineEpisodes(const TaskData& d) {
  std::vector<pipeline::EpisodeData> eps;
  for (const auto& ep : d.train) {
    pipeline::EpisodeData e;
    for (const auto& w : ep.windows) {
      pipeline::WindowData wd;
      wd.skill = w.skill;
      wd.features = d.train_features.middleRows(w.row_begin, w.rows);
      wd.labels = d.train_labels.middleRows(w.row_begin, w.rows);
      e.windows.push_back(std::move(wd));
    }
    eps.push_back(std::move(e));
  }
  return eps;
}

// The settings the experiment side of these tests uses (λ 0.1, 60 steps, seed 3, history).
pipeline::TrainOptions PipelineOptions() {
  pipeline::TrainOptions po;
  po.lambda = 0.1;
  po.steps = 60;
  po.seed = 3;
  po.history = true;
  return po;
}

// ConceptTree here is the product's pipeline: TrainConceptTree on the same frames gives the
// same concept layer and the same tree, with the tree on held-out concepts (both defaults) and
// on in-sample ones.
void ExpectConceptTreeEqualsThePipeline(const TaskData& d, bool held_out) {
  ConceptLayerConfig cfg;
  cfg.lambda = 0.1;
  cfg.steps = 60;
  cfg.seed = 3;
  cfg.held_out_decision_concepts = held_out;
  auto c = TrainConceptOutputs(d, cfg);
  ASSERT_TRUE(c.ok()) << c.status();
  if (held_out) {
    EXPECT_GT((c->decision_c - c->train_c).cwiseAbs().maxCoeff(), 1e-3) << "held-out values are another layer's";
  } else {
    EXPECT_EQ(c->decision_c, c->train_c);
  }
  auto rows = BuildTreeRows(d, c->decision_c, true);
  ASSERT_TRUE(rows.ok());
  auto run = FitAndEvaluateTree(d, *rows, c->test_c, 7, 3);
  ASSERT_TRUE(run.ok()) << run.status();

  const std::vector<pipeline::EpisodeData> eps = PipelineEpisodes(d);
  pipeline::TrainOptions po = PipelineOptions();
  po.held_out_decision_concepts = held_out;
  po.choose_decision_concepts = false;
  auto mf = pipeline::TrainConceptTree(eps, d.task->concepts, "heat-bread", {}, po);
  ASSERT_TRUE(mf.ok()) << mf.status();
  auto policy = pipeline::ConceptTreePolicy::Load(*mf);
  ASSERT_TRUE(policy.ok());
  const tree::TreeModel& t = policy->tree();
  EXPECT_EQ(t.feature, run->model.feature);
  EXPECT_EQ(t.threshold, run->model.threshold);
  EXPECT_EQ(t.children_left, run->model.children_left);
  EXPECT_EQ(t.classes, run->model.classes);
  // And the policy decides the test steps as the runner does.
  for (const auto& ep : d.test) {
    std::optional<Eigen::VectorXd> prev;
    for (const auto& st : ep.steps) {
      auto cv = policy->ConceptsBatch(d.test_features.row(st.row));
      ASSERT_TRUE(cv.ok());
      Eigen::VectorXd cur = cv->row(0).transpose();
      auto dec = policy->Decide(cur, prev ? &*prev : nullptr);
      ASSERT_TRUE(dec.ok());
      EXPECT_EQ(dec->skill, run->model.classes[run->paths[st.row].predicted_class]);
      prev = cur;
    }
  }
  // Tree statistics are consistent with the tree.
  EXPECT_EQ(run->stats.internal_nodes, run->model.num_internal_nodes());
  EXPECT_EQ(run->leaves, run->model.num_leaves());
  double imp = 0;
  for (double v : run->importance) imp += v;
  EXPECT_LE(imp, 1.0 + 1e-9);
}

TEST_F(ExperimentData, ConceptTreeEqualsThePipeline) { ExpectConceptTreeEqualsThePipeline(data(), true); }

// The default: the reading that decides left-out training episodes better, the same choice in
// the pipeline (recorded in the model's metrics) as from the experiment's two readings.
TEST_F(ExperimentData, ThePipelineChoosesTheReadingAsTheExperimentDoes) {
  const TaskData& d = data();
  ConceptLayerConfig cfg;
  cfg.lambda = 0.1;
  cfg.steps = 60;
  cfg.seed = 3;
  cfg.held_out_decision_concepts = true;
  auto c = TrainConceptOutputs(d, cfg);
  ASSERT_TRUE(c.ok()) << c.status();
  auto in = ConceptEpisodes(d, c->train_c);
  auto out = ConceptEpisodes(d, c->decision_c);
  ASSERT_TRUE(in.ok() && out.ok());
  tree::TreeOptions to;
  to.max_depth = 7;
  to.random_state = 3;
  auto choice = pipeline::ChooseDecisionConcepts(*in, *out, d.task->concepts, true, to);
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_GE(choice->in_sample_accuracy, 0.0);
  EXPECT_LE(choice->held_out_accuracy, 1.0);
  EXPECT_EQ(choice->held_out, choice->held_out_accuracy > choice->in_sample_accuracy);
  EXPECT_FALSE(pipeline::ChooseDecisionConcepts(*in, {}, d.task->concepts, true, to).ok());

  const std::vector<pipeline::EpisodeData> eps = PipelineEpisodes(d);
  pipeline::TrainOptions po = PipelineOptions();
  po.held_out_decision_concepts = true;
  po.choose_decision_concepts = true;
  auto mf = pipeline::TrainConceptTree(eps, d.task->concepts, "heat-bread", {}, po);
  ASSERT_TRUE(mf.ok()) << mf.status();
  const auto& metrics = mf->training().metrics();
  ASSERT_TRUE(metrics.count("decision_concepts_held_out"));
  EXPECT_EQ(metrics.at("decision_concepts_held_out"), choice->held_out ? 1.0 : 0.0);
  EXPECT_DOUBLE_EQ(metrics.at("loo_step_accuracy_in_sample"), choice->in_sample_accuracy);
  EXPECT_DOUBLE_EQ(metrics.at("loo_step_accuracy_held_out"), choice->held_out_accuracy);
  auto rows = BuildTreeRows(d, choice->held_out ? c->decision_c : c->train_c, true);
  ASSERT_TRUE(rows.ok());
  auto run = FitAndEvaluateTree(d, *rows, c->test_c, 7, 3);
  ASSERT_TRUE(run.ok());
  auto policy = pipeline::ConceptTreePolicy::Load(*mf);
  ASSERT_TRUE(policy.ok());
  EXPECT_EQ(policy->tree().threshold, run->model.threshold);
}
TEST_F(ExperimentData, ConceptTreeOnInSampleConceptsEqualsThePipeline) {
  ExpectConceptTreeEqualsThePipeline(data(), false);
}

TEST_F(ExperimentData, LinearHeadsAndInterventions) {
  const TaskData& d = data();
  ConceptLayerConfig cfg;
  cfg.steps = 80;
  auto c = TrainConceptOutputs(d, cfg);
  ASSERT_TRUE(c.ok());
  for (auto sel : {LinearConfig::Selection::kWongTolerance, LinearConfig::Selection::kConceptsPerClass,
                   LinearConfig::Selection::kFixedLambda}) {
    for (bool h : {false, true}) {
      LinearConfig lc;
      lc.selection = sel;
      lc.path_points = 10;
      lc.max_rows = 200;
      auto r = FitAndEvaluateLinear(d, c->train_u, c->test_u, h, lc);
      ASSERT_TRUE(r.ok()) << r.status();
      EXPECT_GE(r->eval.cr, 0.0);
      EXPECT_LE(r->eval.cr, 1.0);
      EXPECT_EQ(r->model.num_features(), h ? 2 * d.num_concepts() : d.num_concepts());
      EXPECT_LE(r->stats.used_concepts, d.num_concepts());
      if (sel == LinearConfig::Selection::kConceptsPerClass) {
        EXPECT_LE(r->stats.concepts_per_class, 5.0);
      }
      if (sel == LinearConfig::Selection::kFixedLambda) {
        EXPECT_DOUBLE_EQ(r->lambda, 7e-4);
      }
    }
  }
  auto rows = BuildTreeRows(d, c->train_c, true);
  ASSERT_TRUE(rows.ok());
  auto run = FitAndEvaluateTree(d, *rows, c->test_c, 3, 0);
  ASSERT_TRUE(run.ok());
  auto iv = StudyInterventions(d, *run);
  ASSERT_TRUE(iv.ok()) << iv.status();
  int wrong = 0;
  for (const auto& ep : d.test)
    for (const auto& st : ep.steps) wrong += run->model.classes[run->paths[st.row].predicted_class] != st.expected;
  EXPECT_EQ(iv->errors, wrong);
  EXPECT_EQ(static_cast<int>(iv->cases.size()), wrong);
  // Every diagnosed wrong decision is fixed by its suggested edits (issue 14: by construction).
  EXPECT_EQ(iv->fixed, iv->diagnosed);
  EXPECT_LE(iv->diagnosed, iv->errors);
  EXPECT_LE(iv->single_edit, iv->diagnosed);
  int single = 0;
  for (const auto& cs : iv->cases) {
    if (!cs.diagnosed) continue;
    EXPECT_FALSE(cs.path_before.empty());
    EXPECT_TRUE(cs.fixed) << cs.expected << " → " << cs.after;
    EXPECT_EQ(cs.after, cs.expected);
    EXPECT_GE(cs.edits, 1);
    single += cs.edits == 1;
    EXPECT_EQ(cs.truth_agrees, (cs.suggested > 0.5) == (cs.truth == 1));
  }
  EXPECT_EQ(single, iv->single_edit);
  // Every wrong decision whose expert skill a leaf predicts has a counterfactual, never with
  // more edits than the diagnosis (which keeps to the nearest path).
  int with_cf = 0;
  for (const auto& cs : iv->cases) {
    if (cs.counterfactual_edits < 0) continue;
    ++with_cf;
    EXPECT_GE(cs.counterfactual_edits, 1);
    if (cs.diagnosed) {
      EXPECT_LE(cs.counterfactual_edits, cs.edits);
    }
  }
  EXPECT_EQ(with_cf, iv->counterfactuals);
  EXPECT_EQ(iv->counterfactuals, iv->diagnosed);
}

TEST(Paper, NumbersAsPrinted) {
  auto v = PaperMainResult("ConceptTree", true, "heat-bread");
  ASSERT_TRUE(v);
  EXPECT_DOUBLE_EQ(v->mean, 84.57);
  EXPECT_DOUBLE_EQ(v->std, 4.64);
  EXPECT_DOUBLE_EQ(PaperMainResult("ConceptSLC", false, "fruits-snacks")->mean, 85.71);
  EXPECT_FALSE(PaperMainResult("Nope", true, "cola"));
  EXPECT_EQ(PaperSkillLossResult(1.0, "coffee")->depth, 10);
  EXPECT_DOUBLE_EQ(PaperInterpretabilityFor("coffee")->tree_in.mean, 55.40);
}

TEST(Progress, Durations) {
  EXPECT_EQ(ProgressBar::FormatDuration(65), "1:05");
  EXPECT_EQ(ProgressBar::FormatDuration(3723), "1:02:03");
  ProgressBar bar(10, false);
  bar.Advance(20, "x");
  EXPECT_EQ(bar.done(), 10);
}

// A whole (tiny) run through the writers.
TEST(RunExperiment, TinyEndToEnd) {
  ExperimentOptions o = ExperimentOptions::Tiny("heat-bread");
  o.seeds = 1;
  o.data.train_episodes = 2;
  o.data.test_episodes = 2;
  o.concept_steps = 40;
  o.depths = {1, 7};
  o.lambdas = {0.0, 0.1};
  o.lambda_depth_max = 5;
  o.linear_path_points = 6;
  o.progress = false;
  auto r = RunExperiment(o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->methods.size(), 8u);
  const std::string dir = ::testing::TempDir() + "/exp_tiny";
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(WriteOutputs(*r, dir).ok());
  auto js = util::ReadFile(dir + "/results.json");
  ASSERT_TRUE(js.ok());
  const nlohmann::json j = nlohmann::json::parse(*js);
  std::set<std::pair<std::string, bool>> seen;
  for (const auto& row : j["rows"]) {
    seen.insert({row["method"].get<std::string>(), row["history"].get<bool>()});
    ASSERT_TRUE(row["cr_mean"].is_number());
    EXPECT_GE(row["cr_mean"].get<double>(), 0.0);
    EXPECT_LE(row["cr_mean"].get<double>(), 1.0);
  }
  for (const auto& m : MethodNames())
    for (bool h : {false, true}) EXPECT_TRUE(seen.count({m, h})) << m << " " << h;
  EXPECT_EQ(j["ablations"]["settings"].size(), 6u);
  EXPECT_EQ(j["ablations"]["lambda_best_depth"].size(), 2u);
  EXPECT_TRUE(j["interventions"]["total"].contains("fix_rate"));
  ASSERT_EQ(j["diagnostics"]["oracle_perception"].size(), 2u);
  for (const auto& row : j["diagnostics"]["oracle_perception"]) EXPECT_TRUE(row["cr_mean"].is_number());
  for (const char* f : {"report.md", "depth_ablation.png", "tree_complexity.png", "concept_importance_heat-bread.png",
                        "tree_heat-bread.dot"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  auto md = util::ReadFile(dir + "/report.md");
  ASSERT_TRUE(md.ok());
  EXPECT_THAT(*md, HasSubstr("Completion rate (Table 1 analogue)"));
  EXPECT_THAT(*md, HasSubstr("(84.57 ± 4.64)"));
  // Every ConceptTree test decision enters the gating curve; the VLM policy is not run.
  ASSERT_EQ(j["gating"].size(), 2u);
  for (const auto& g : j["gating"]) {
    EXPECT_EQ(g["decisions"], 14);  // 2 test episodes x 7 steps, 1 seed
    EXPECT_EQ(g["margin"]["curve_bound_sent_caught"].back()[1].get<double>() <= 1.0, true);
  }
  EXPECT_THAT(*md, HasSubstr("### 4.1 Uncertainty gating"));
  EXPECT_THAT(*md, HasSubstr("| VLM Policy | not run"));
  EXPECT_TRUE(j["vlm_policy"].empty());
}

}  // namespace
}  // namespace concepttree::experiment
