// The whole service path on real processes (issue: the services):
// import simulated episodes -> train over RPC while watching progress -> activate ->
// predict from frames -> audit returns the stored decisions with their paths ->
// intervene on one -> diagnose one -> a second job reuses the feature cache -> the
// concept and policy services switch models under load without a failed request.
#include <atomic>
#include <filesystem>
#include <set>
#include <thread>

#include "common/image/image.h"
#include "common/pipeline/concept_tree.h"
#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/sim/task.h"
#include "common/sim/task_proto.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "tests/services/local_stack.h"

namespace concepttree {
namespace {

using services::MakeChannel;
using services::SetDeadline;

constexpr char kTask[] = "heat-bread";

class StackIntegration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto s = testing::LocalStack::Start({"store", "concept", "policy", "trainer"});
    ASSERT_TRUE(s.ok()) << s.status();
    stack_ = s->release();
  }
  static void TearDownTestSuite() {
    delete stack_;
    stack_ = nullptr;
  }
  static testing::LocalStack* stack_;
};
testing::LocalStack* StackIntegration::stack_ = nullptr;

v1::TrainingJob WatchToEnd(v1::TrainerService::Stub* trainer, const std::string& job_id,
                           std::vector<v1::TrainingJob>* updates) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 600000);
  v1::WatchJobRequest wr;
  wr.set_job_id(job_id);
  auto reader = trainer->WatchJob(&ctx, wr);
  v1::WatchJobResponse item;
  v1::TrainingJob last;
  while (reader->Read(&item)) {
    const v1::TrainingJob& j = item.job();
    updates->push_back(j);
    last = j;
  }
  EXPECT_TRUE(reader->Finish().ok());
  return last;
}

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(StackIntegration, WholePath) {
  auto store = v1::StoreService::NewStub(MakeChannel(stack_->Address("store")));
  auto trainer = v1::TrainerService::NewStub(MakeChannel(stack_->Address("trainer")));
  auto policy = v1::PolicyService::NewStub(MakeChannel(stack_->Address("policy")));

  // 1. The task (its concept set and skill library, as `ctree store init-task` stores them),
  // then simulated training episodes, written in the episode format and imported.
  {
    const sim::TaskSpec& spec = sim::GetTask(kTask);
    v1::PutConceptSetRequest set;
    set.mutable_concept_set()->set_task(spec.id);
    set.mutable_concept_set()->set_frozen(true);
    for (const std::string& c : spec.concepts) set.mutable_concept_set()->add_concepts()->set_name(c);
    v1::PutConceptSetResponse set_out;
    grpc::ClientContext c1;
    SetDeadline(&c1, 10000);
    ASSERT_TRUE(store->PutConceptSet(&c1, set, &set_out).ok());
    v1::PutSkillLibraryRequest lib;
    *lib.mutable_library() = sim::SkillLibraryProto(spec);
    v1::PutSkillLibraryResponse lib_out;
    grpc::ClientContext c2;
    SetDeadline(&c2, 10000);
    ASSERT_TRUE(store->PutSkillLibrary(&c2, lib, &lib_out).ok());
  }
  int64_t total_frames = 0;
  for (int e = 0; e < 3; ++e) {
    auto ep = sim::GenerateEpisode(kTask, sim::Split::kTrain, 100 + e);
    ASSERT_TRUE(ep.ok()) << ep.status();
    const std::string dir = stack_->data_dir() + "/episodes/train_" + std::to_string(e);
    ASSERT_TRUE(sim::WriteEpisodeDir(*ep, dir).ok());
    v1::ImportEpisodeRequest req;
    req.set_path(dir);
    req.set_robot_id("panda-sim");
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 120000);
    v1::ImportEpisodeResponse imported;
    const grpc::Status st = store->ImportEpisode(&ctx, req, &imported);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const v1::Episode& out = imported.episode();
    EXPECT_EQ(out.task(), kTask);
    EXPECT_EQ(out.num_frames(), ep->num_frames());
    total_frames += out.num_frames();
  }
  // A corrupt directory is refused and leaves nothing behind.
  {
    const std::string bad = stack_->data_dir() + "/episodes/bad";
    std::filesystem::create_directories(bad);
    FILE* f = std::fopen((bad + "/episode.json").c_str(), "w");
    std::fputs("{not json", f);
    std::fclose(f);
    v1::ImportEpisodeRequest req;
    req.set_path(bad);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    v1::ImportEpisodeResponse out;
    EXPECT_FALSE(store->ImportEpisode(&ctx, req, &out).ok());
    v1::ListEpisodesRequest lr;
    lr.set_task(kTask);
    v1::ListEpisodesResponse eps;
    grpc::ClientContext c2;
    SetDeadline(&c2, 10000);
    ASSERT_TRUE(store->ListEpisodes(&c2, lr, &eps).ok());
    EXPECT_EQ(eps.episodes_size(), 3);
  }

  // 2. Train over RPC while watching progress.
  v1::StartTrainingRequest tr;
  tr.set_task(kTask);
  tr.set_history(true);
  tr.set_steps(300);
  tr.set_seed(1);
  tr.set_validation_fraction(0.34);
  v1::TrainingJob job;
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    v1::StartTrainingResponse started;
    ASSERT_TRUE(trainer->StartTraining(&ctx, tr, &started).ok());
    job = started.job();
  }
  std::vector<v1::TrainingJob> updates;
  const v1::TrainingJob done = WatchToEnd(trainer.get(), job.job_id(), &updates);
  ASSERT_EQ(done.state(), v1::JOB_STATE_SUCCEEDED) << done.error();
  std::set<v1::TrainingStage> stages;
  int loss_updates = 0;
  for (const auto& u : updates) {
    stages.insert(u.stage());
    loss_updates += u.stage() == v1::TRAINING_STAGE_CONCEPT_LAYER && u.loss() > 0;
  }
  EXPECT_TRUE(stages.count(v1::TRAINING_STAGE_ENCODING) && stages.count(v1::TRAINING_STAGE_CONCEPT_LAYER) &&
              stages.count(v1::TRAINING_STAGE_TREE));
  EXPECT_GT(loss_updates, 5) << "progress streamed during the concept-layer stage";
  EXPECT_EQ(done.encoded_features(), total_frames);
  EXPECT_EQ(done.cached_features(), 0);
  EXPECT_TRUE(done.metrics().count("val_step_accuracy"));
  // No skill library in the store yet: λ and depth resolve to 0.1 and 7, shown in the job.
  EXPECT_TRUE(done.request().has_skill_loss_weight());
  EXPECT_DOUBLE_EQ(done.request().skill_loss_weight(), 0.1);
  EXPECT_EQ(done.request().max_depth(), 7);
  const std::string v1_version = done.model_version();

  // 3. Activate.
  {
    v1::DeployModelRequest ar;
    ar.set_model_version(v1_version);
    v1::DeployModelResponse deployed;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 30000);
    const grpc::Status st = trainer->DeployModel(&ctx, ar, &deployed);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const v1::ModelInfo& info = deployed.model();
    EXPECT_TRUE(info.active());
  }

  // 4. Predict from the frames of a held-out test episode (decision frames).
  auto test_ep = sim::GenerateEpisode(kTask, sim::Split::kTest, 7);
  ASSERT_TRUE(test_ep.ok());
  const std::string episode_id = "test-episode-7";
  std::vector<v1::Decision> decisions;
  for (const auto& w : test_ep->windows) {
    auto png = image::EncodeImage(w.frames[0]);
    ASSERT_TRUE(png.ok());
    v1::PredictRequest pr;
    pr.set_task(kTask);
    pr.set_episode_id(episode_id);
    pr.set_step(w.step);
    pr.set_expected_skill(w.skill);
    pr.set_robot_id("panda-sim");
    pr.mutable_frame()->set_image(*png);
    pr.mutable_frame()->set_encoding(v1::IMAGE_ENCODING_PNG);
    v1::PredictResponse predicted;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 30000);
    const grpc::Status st = policy->Predict(&ctx, pr, &predicted);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const v1::Decision& d = predicted.decision();
    EXPECT_EQ(d.model_version(), v1_version);
    // The decision is the leaf's most likely skill, reached by the printed path: every step's
    // branch is the side of its threshold the value falls on.
    ASSERT_GT(d.path().steps_size(), 0);
    for (const auto& step : d.path().steps())
      EXPECT_EQ(step.branch(), step.value() <= step.threshold() ? v1::BRANCH_LEFT : v1::BRANCH_RIGHT)
          << step.concept_name() << " = " << step.value() << " vs " << step.threshold();
    ASSERT_GT(d.leaf_distribution_size(), 0);
    double best = -1;
    std::string argmax;
    for (const auto& p : d.leaf_distribution())
      if (p.probability() > best) best = p.probability(), argmax = p.skill();
    EXPECT_EQ(d.skill(), argmax);
    decisions.push_back(d);
  }

  // 5. The stored decisions come back from an audit query, with their paths.
  {
    v1::AuditRequest ar;
    ar.set_episode_id(episode_id);
    ar.set_page_size(3);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 30000);
    auto reader = store->Audit(&ctx, ar);
    v1::AuditResponse page;
    std::vector<v1::Decision> got;
    int pages = 0;
    while (reader->Read(&page)) {
      ++pages;
      for (const auto& d : page.decisions()) got.push_back(d);
    }
    ASSERT_TRUE(reader->Finish().ok());
    ASSERT_EQ(got.size(), decisions.size());
    EXPECT_GE(pages, 2) << "paged";
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].decision_id(), decisions[i].decision_id());
      EXPECT_EQ(got[i].path().SerializeAsString(), decisions[i].path().SerializeAsString());
    }
  }

  // 6. Intervene on one: flip the concept at its root node and see the new path.
  const v1::Decision& d0 = decisions[1];
  {
    const auto& root = d0.path().steps(0);
    v1::InterveneRequest ir;
    ir.set_decision_id(d0.decision_id());
    auto* e = ir.add_edits();
    e->set_concept_name(root.concept_name());
    e->set_copy(root.copy());
    e->set_value(root.branch() == v1::BRANCH_LEFT ? 1.0 : 0.0);
    ir.set_operator_id("test");
    v1::InterveneResponse intervened;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    const grpc::Status st = policy->Intervene(&ctx, ir, &intervened);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const v1::Intervention& iv = intervened.intervention();
    ASSERT_GT(iv.new_path().steps_size(), 0);
    EXPECT_NE(iv.new_path().steps(0).branch(), root.branch()) << "the edited root predicate flips";
    v1::AuditRequest ar;
    ar.set_episode_id(episode_id);
    ar.set_intervened(v1::INTERVENTION_FILTER_INTERVENED);
    grpc::ClientContext c2;
    SetDeadline(&c2, 10000);
    auto reader = store->Audit(&c2, ar);
    v1::AuditResponse page;
    int n = 0;
    while (reader->Read(&page)) n += page.decisions_size();
    ASSERT_TRUE(reader->Finish().ok());
    EXPECT_EQ(n, 1);
  }

  // 7. Diagnose one against a skill the tree predicted for another decision (so a leaf
  // predicts it): the diagnosis names the node where the two paths part.
  {
    std::string other;
    for (const auto& d : decisions)
      if (d.skill() != d0.skill()) {
        other = d.skill();
        break;
      }
    ASSERT_FALSE(other.empty()) << "the episode's decisions all chose " << d0.skill();
    v1::DiagnoseRequest dr;
    dr.set_decision_id(d0.decision_id());
    dr.set_expected_skill(other);
    v1::DiagnoseResponse dg;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    const grpc::Status st = policy->Diagnose(&ctx, dr, &dg);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_FALSE(dg.concept_name().empty());
    EXPECT_GE(dg.shared_prefix(), 1);
    EXPECT_NE(dg.taken(), dg.required());
    // The suggested edits reach the expected skill; sent back as the operator's intervention,
    // they give it too (issue 14: an edit that really fixes the decision).
    EXPECT_EQ(dg.skill_after_edit(), other);
    ASSERT_GE(dg.edits_size(), 1);
    EXPECT_EQ(dg.edits(0).concept_name(), dg.concept_name());
    EXPECT_EQ(dg.edits(0).value(), dg.suggested_value());
    EXPECT_EQ(dg.single_edit(), dg.edits_size() == 1);
    EXPECT_GT(dg.suggested_value(), dg.has_lower_bound() ? dg.lower_bound() : -1e300);
    EXPECT_LE(dg.suggested_value(), dg.has_upper_bound() ? dg.upper_bound() : 1e300);
    v1::InterveneRequest ir;
    ir.set_decision_id(d0.decision_id());
    *ir.mutable_edits() = dg.edits();
    ir.set_operator_id("stack-test");
    v1::InterveneResponse iv;
    grpc::ClientContext c2;
    SetDeadline(&c2, 10000);
    const grpc::Status is = policy->Intervene(&c2, ir, &iv);
    ASSERT_TRUE(is.ok()) << is.error_message();
    EXPECT_EQ(iv.intervention().new_skill(), other);

    // The counterfactual for the same skill: no more edits than the diagnosis, its path ends
    // at a leaf of that skill; kept with the decision when the operator asks.
    v1::CounterfactualRequest cr;
    cr.set_decision_id(d0.decision_id());
    cr.set_skill(other);
    v1::CounterfactualResponse cf;
    grpc::ClientContext c3;
    SetDeadline(&c3, 10000);
    const grpc::Status cs = policy->Counterfactual(&c3, cr, &cf);
    ASSERT_TRUE(cs.ok()) << cs.error_message();
    EXPECT_EQ(cf.predicted_skill(), d0.skill());
    ASSERT_GE(cf.counterfactual().edits_size(), 1);
    EXPECT_LE(cf.counterfactual().edits_size(), dg.edits_size());
    EXPECT_TRUE(cf.counterfactual().edits(0).has_before());
    EXPECT_GT(cf.counterfactual().total_change(), 0);
    EXPECT_GE(cf.counterfactual().path().steps_size(), 1);
    v1::PutCounterfactualRequest put;
    *put.mutable_counterfactual() = cf.counterfactual();
    v1::PutCounterfactualResponse stored;
    grpc::ClientContext c4;
    SetDeadline(&c4, 10000);
    ASSERT_TRUE(store->PutCounterfactual(&c4, put, &stored).ok());
    v1::ListCounterfactualsRequest lr;
    lr.set_decision_id(d0.decision_id());
    v1::ListCounterfactualsResponse listed;
    grpc::ClientContext c5;
    SetDeadline(&c5, 10000);
    ASSERT_TRUE(store->ListCounterfactuals(&c5, lr, &listed).ok());
    ASSERT_EQ(listed.counterfactuals_size(), 1);
    EXPECT_EQ(listed.counterfactuals(0).skill(), other);
    EXPECT_EQ(listed.counterfactuals(0).counterfactual_id(), stored.counterfactual().counterfactual_id());

    // A skill outside the library is the caller's mistake, named.
    cr.set_skill("teleport(bread)");
    grpc::ClientContext c6;
    SetDeadline(&c6, 10000);
    const grpc::Status unknown = policy->Counterfactual(&c6, cr, &cf);
    EXPECT_EQ(unknown.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(unknown.error_message().find("teleport(bread)"), std::string::npos) << unknown.error_message();
  }

  // 8. A second job on the same frames reuses the feature cache; the task's skill library now
  // holds training defaults, which the job takes for its unset λ and depth.
  {
    v1::PutSkillLibraryRequest lib;
    *lib.mutable_library() = sim::SkillLibraryProto(sim::GetTask(kTask));
    lib.mutable_library()->mutable_training_defaults()->set_skill_loss_weight(0.5);
    lib.mutable_library()->mutable_training_defaults()->set_max_depth(4);
    v1::PutSkillLibraryResponse stored;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    ASSERT_TRUE(store->PutSkillLibrary(&ctx, lib, &stored).ok());
  }
  tr.set_seed(2);
  tr.set_history(false);
  tr.set_decision_concepts(v1::DECISION_CONCEPTS_IN_SAMPLE);
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    v1::StartTrainingResponse started;
    ASSERT_TRUE(trainer->StartTraining(&ctx, tr, &started).ok());
    job = started.job();
  }
  updates.clear();
  const v1::TrainingJob done2 = WatchToEnd(trainer.get(), job.job_id(), &updates);
  ASSERT_EQ(done2.state(), v1::JOB_STATE_SUCCEEDED) << done2.error();
  EXPECT_EQ(done2.cached_features(), total_frames);
  EXPECT_EQ(done2.encoded_features(), 0);
  const std::string v2_version = done2.model_version();
  ASSERT_NE(v1_version, v2_version);
  EXPECT_DOUBLE_EQ(done2.request().skill_loss_weight(), 0.5);
  EXPECT_EQ(done2.request().max_depth(), 4);
  {
    v1::GetModelRequest gm;
    gm.set_model_version(v2_version);
    v1::GetModelResponse model;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    ASSERT_TRUE(store->GetModel(&ctx, gm, &model).ok());
    EXPECT_DOUBLE_EQ(model.model().training().skill_loss_weight(), 0.5);
    EXPECT_EQ(model.model().training().max_depth(), 4);
    EXPECT_LE(pipeline::ConceptTreePolicy::Load(model.model())->tree().max_depth(), 4);
  }
  // A bad explicit setting is refused at once, naming the field.
  {
    v1::StartTrainingRequest bad = tr;
    bad.set_max_depth(0);
    v1::StartTrainingResponse j;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    const grpc::Status st = trainer->StartTraining(&ctx, bad, &j);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(st.error_message(), ::testing::HasSubstr("max_depth must be >= 1"));
  }

  // 9. Switch models under load: no request may fail.
  auto png = image::EncodeImage(test_ep->windows[0].frames[0]);
  ASSERT_TRUE(png.ok());
  std::atomic<bool> stop{false};
  std::atomic<int> ok{0}, failed{0};
  std::set<std::string> seen_versions;
  std::mutex mu;
  std::vector<std::thread> clients;
  for (int t = 0; t < 3; ++t) {
    clients.emplace_back([&, t] {
      auto p = v1::PolicyService::NewStub(MakeChannel(stack_->Address("policy")));
      while (!stop) {
        v1::PredictRequest pr;
        pr.set_task(kTask);
        pr.set_episode_id("load-" + std::to_string(t));
        pr.mutable_frame()->set_image(*png);
        pr.mutable_frame()->set_encoding(v1::IMAGE_ENCODING_PNG);
        v1::PredictResponse predicted;
        grpc::ClientContext ctx;
        SetDeadline(&ctx, 30000);
        if (p->Predict(&ctx, pr, &predicted).ok()) {
          const v1::Decision& d = predicted.decision();
          ++ok;
          std::lock_guard<std::mutex> lock(mu);
          seen_versions.insert(d.model_version());
        } else {
          ++failed;
        }
      }
    });
  }
  for (int i = 0; i < 6; ++i) {
    v1::DeployModelRequest ar;
    ar.set_model_version(i % 2 == 0 ? v2_version : v1_version);
    v1::DeployModelResponse info;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 30000);
    EXPECT_TRUE(trainer->DeployModel(&ctx, ar, &info).ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  stop = true;
  for (auto& c : clients) c.join();
  EXPECT_EQ(failed.load(), 0);
  EXPECT_GT(ok.load(), 10);
  EXPECT_EQ(seen_versions.size(), 2u) << "both versions served during the switches";
}

}  // namespace
}  // namespace concepttree
