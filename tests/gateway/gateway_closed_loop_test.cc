// The closed loop on real processes: store, ingest, concept, policy and gateway services
// and the simulated controller (camera → ingest → concept → policy → gateway → controller),
// one short episode per mode, asserted from the store's records (episode, frames,
// decisions with expected skills, the override) and the gateway's command results.
//
// The model is trained in the test on the simulated cell's own camera path (SimCell →
// wire frame → PrepareFrame → classic encoder), for the scene the controller then runs:
// this test checks the plumbing, not generalisation.
#include "tests/gateway/closed_loop_fixture.h"

#include <tuple>

#include <nlohmann/json.hpp>

#include "common/util/csv.h"

namespace concepttree::closed_loop_test {
namespace {


TEST_F(ClosedLoop, EvaluationEpisode) {
  const auto& expert = sim::GetTask(kTask).expert_sequence;
  const v1::EpisodeReport rep = Run(Request(v1::EPISODE_MODE_EVALUATION));
  ASSERT_EQ(rep.steps_size(), static_cast<int>(expert.size())) << rep.end_reason();
  EXPECT_TRUE(rep.completed()) << rep.end_reason();
  EXPECT_EQ(rep.end_reason(), "task complete");
  int correct = 0;
  for (int i = 0; i < rep.steps_size(); ++i) {
    const auto& s = rep.steps(i);
    EXPECT_EQ(s.expected_skill(), expert[i]);
    EXPECT_EQ(s.executed_skill(), expert[i]) << "the expected skill is executed";
    EXPECT_EQ(s.command_state(), v1::COMMAND_STATE_SUCCEEDED) << s.reason();
    EXPECT_EQ(s.correct(), s.predicted_skill() == expert[i]);
    correct += s.correct();
  }
  EXPECT_DOUBLE_EQ(rep.completion_rate(), static_cast<double>(rep.correct_prefix()) / expert.size());
  EXPECT_EQ(rep.mistakes(), rep.steps_size() - correct);
  // The model was trained on this very scene.
  EXPECT_GE(correct, rep.steps_size() - 1);
  ExpectRecordsMatch(rep);

  // The store's records: expected skills with the decisions, mismatches findable.
  const auto decisions = Audit(rep.episode_id());
  for (int i = 0; i < static_cast<int>(decisions.size()); ++i) EXPECT_EQ(decisions[i].expected_skill(), expert[i]);
  EXPECT_EQ(static_cast<int>(Audit(rep.episode_id(), true).size()), rep.mistakes());
  {
    v1::GetEpisodeRequest gr;
    gr.set_episode_id(rep.episode_id());
    v1::GetEpisodeResponse got;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    ASSERT_TRUE(store_->GetEpisode(&ctx, gr, &got).ok());
    const v1::Episode& e = got.episode();
    EXPECT_EQ(e.split(), "evaluation");
    EXPECT_EQ(e.robot_id(), kRobot);
    ASSERT_EQ(e.steps_size(), static_cast<int>(expert.size()));
    EXPECT_EQ(e.steps(3).skill(), expert[3]);
  }
  // The camera path recorded the skill windows under the episode id (ingest stores them
  // asynchronously: the last window may still be on its way).
  std::map<int, int> per_step;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  do {
    per_step.clear();
    v1::ListFramesRequest lr;
    lr.set_episode_id(rep.episode_id());
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 20000);
    auto reader = store_->ListFrames(&ctx, lr);
    v1::ListFramesResponse item;
    while (reader->Read(&item)) {
      const v1::Frame& f = item.frame();
      ++per_step[f.step()];
      EXPECT_GE(f.window_index(), 0);
      EXPECT_LT(f.window_index(), 50);
    }
    EXPECT_TRUE(reader->Finish().ok());
    if (per_step.size() == expert.size() && per_step.rbegin()->second == 50) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  } while (std::chrono::steady_clock::now() < until);
  EXPECT_EQ(static_cast<int>(per_step.size()), static_cast<int>(expert.size()));
  // A few frames may be dropped under load (bounded queues drop the oldest); most arrive.
  for (const auto& [step, n] : per_step) EXPECT_GT(n, 25) << "step " << step;
}

TEST_F(ClosedLoop, AutonomousEpisode) {
  auto req = Request(v1::EPISODE_MODE_AUTONOMOUS);
  req.set_max_steps(10);
  const v1::EpisodeReport rep = Run(req);
  ASSERT_GT(rep.steps_size(), 0) << rep.end_reason();
  for (const auto& s : rep.steps()) EXPECT_EQ(s.executed_skill(), s.predicted_skill());
  ExpectRecordsMatch(rep);
  // Trained on this scene, the policy solves it.
  EXPECT_TRUE(rep.completed()) << rep.end_reason();
  EXPECT_EQ(rep.steps_size(), static_cast<int>(sim::GetTask(kTask).num_steps()));
  for (const auto& d : Audit(rep.episode_id())) EXPECT_TRUE(d.expected_skill().empty());
  // Every step says where its time went, hop by hop, and `ctree audit --timings` shows it.
  for (const auto& s : rep.steps()) {
    const v1::DecisionTimings& t = s.timings();
    EXPECT_GT(t.ingest_ms(), 0) << "step " << s.step();
    EXPECT_GT(t.encode_ms(), 0);
    EXPECT_GT(t.concept_ms(), t.encode_ms()) << "the concept call contains the encoder";
    EXPECT_GT(t.predict_ms(), t.concept_ms()) << "the policy call contains the concept call";
    EXPECT_GT(t.store_ms(), 0);
    EXPECT_GT(t.command_ms(), 0);
  }
  auto [code, out] = Ctree({"audit", "--episode", rep.episode_id(), "--timings", "--store", stack_->Address("store")});
  EXPECT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("ms: ingest "));
  EXPECT_THAT(out, HasSubstr(" policy call "));
}

// `ctree bench decide` on this stack: robots through the whole path, then the policy alone;
// its figures come out as JSON (no timing is asserted, only that they were measured).
TEST_F(ClosedLoop, BenchDecideDrivesRobotsThroughTheStack) {
  const std::string json = ::testing::TempDir() + "/bench_decide.json";
  const std::vector<std::string> at = {"--gateway", stack_->Address("gateway"), "--ingest", stack_->Address("ingest"),
                                       "--policy", stack_->Address("policy"), "--store", stack_->Address("store"),
                                       "--task", kTask};
  auto bench = [&](std::vector<std::string> flags) {
    flags.insert(flags.begin(), {"bench", "decide"});
    flags.insert(flags.end(), at.begin(), at.end());
    return Ctree(flags);
  };
  auto [code, out] = bench({"--robots", "2", "--hz", "10", "--duration", "3", "--episode-steps", "4", "--json", json});
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("2 robots at 10 Hz"));
  auto j = nlohmann::json::parse(*util::ReadFile(json));
  EXPECT_EQ(j["path"], "whole");
  EXPECT_GT(j["decisions"].get<int>(), 4);
  EXPECT_EQ(j["errors"].get<int>(), 0) << j["error_samples"].dump();
  EXPECT_GT(j["episodes"].get<int>(), 1);
  EXPECT_GT(j["frames_stored"].get<int>(), 0) << "the bench robots' frames carry their episode";
  EXPECT_GT(j["end_to_end_ms"]["n"].get<int>(), 0);
  EXPECT_GT(j["end_to_end_ms"]["p50"].get<double>(), 0);
  EXPECT_EQ(j["hops_ms"]["tree"]["n"], j["decisions"]);
  EXPECT_GT(j["hops_ms"]["gateway -> policy call"]["p50"].get<double>(), 0);

  std::tie(code, out) = bench({"--robots", "3", "--hz", "20", "--duration", "2", "--policy-only", "--json", json});
  ASSERT_EQ(code, 0) << out;
  j = nlohmann::json::parse(*util::ReadFile(json));
  EXPECT_EQ(j["path"], "policy");
  EXPECT_GT(j["decisions"].get<int>(), 10);
  EXPECT_EQ(j["errors"].get<int>(), 0) << j["error_samples"].dump();

  // Bad input: one line naming the problem, nothing run.
  std::tie(code, out) = bench({"--robots", "0"});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("--robots must be in 1..256, got 0"));
  std::tie(code, out) = bench({"--hz", "500"});
  EXPECT_THAT(out, HasSubstr("--hz must be in 0.1..100"));
  std::tie(code, out) = Ctree({"bench", "decide", "--gateway", "10.1.2.3:50056", "--duration", "1"});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("is not a loopback address"));
}

TEST_F(ClosedLoop, SupervisedEpisodeStoresTheOverride) {
  const auto& expert = sim::GetTask(kTask).expert_sequence;
  auto req = Request(v1::EPISODE_MODE_SUPERVISED);
  req.set_max_steps(2);
  req.set_episode_id("supervised-1");
  // The operator: watches every event, approves step 0 and overrides step 1.
  std::atomic<bool> done{false};
  grpc::ClientContext watch_ctx;
  std::vector<std::string> operator_errors;
  std::string override_id;
  std::thread op([&] {
    auto reader = gateway_->WatchEpisode(&watch_ctx, WatchEverythingKept());
    v1::WatchEpisodeResponse item;
    while (reader->Read(&item)) {
      const v1::EpisodeEvent& ev = item.event();
      if (ev.episode_id() != "supervised-1") continue;
      if (ev.kind() == v1::EPISODE_EVENT_AWAITING_APPROVAL && ev.step() == 0) {
        v1::ApproveRequest ap;
        ap.set_episode_id("supervised-1");
        ap.set_decision_id(ev.decision_id());
        ap.set_operator_id("alice");
        v1::ApproveResponse resp;
        grpc::ClientContext c;
        SetDeadline(&c, 5000);
        const grpc::Status st = gateway_->Approve(&c, ap, &resp);
        if (!st.ok()) operator_errors.push_back(st.error_message());
      } else if (ev.kind() == v1::EPISODE_EVENT_AWAITING_APPROVAL && ev.step() == 1) {
        v1::OverrideRequest ov;
        ov.set_episode_id("supervised-1");
        ov.set_decision_id(ev.decision_id());
        ov.set_skill(expert[1]);
        ov.set_reason("operator knows best");
        ov.set_operator_id("alice");
        v1::OverrideResponse resp;
        grpc::ClientContext c;
        SetDeadline(&c, 5000);
        const grpc::Status st = gateway_->Override(&c, ov, &resp);
        if (!st.ok()) operator_errors.push_back(st.error_message());
        override_id = resp.override_id();
      } else if (ev.kind() == v1::EPISODE_EVENT_ENDED) {
        break;
      }
    }
    done = true;
  });
  const v1::EpisodeReport rep = Run(req);
  watch_ctx.TryCancel();
  op.join();
  EXPECT_TRUE(operator_errors.empty()) << operator_errors.front();
  ASSERT_EQ(rep.steps_size(), 2) << rep.end_reason();
  EXPECT_EQ(rep.end_reason(), "step limit (2) reached");
  EXPECT_FALSE(rep.steps(0).overridden());
  EXPECT_EQ(rep.steps(0).executed_skill(), rep.steps(0).predicted_skill());
  EXPECT_TRUE(rep.steps(1).overridden());
  EXPECT_EQ(rep.steps(1).executed_skill(), expert[1]);
  for (const auto& s : rep.steps()) EXPECT_EQ(s.command_state(), v1::COMMAND_STATE_SUCCEEDED) << s.reason();
  ExpectRecordsMatch(rep);
  ASSERT_FALSE(override_id.empty());

  // The override is a row of its own in the store, linked to the decision.
  const auto ov1 = StoredOverrides(rep.steps(1).decision_id());
  ASSERT_EQ(ov1.size(), 1u);
  EXPECT_EQ(ov1[0].override_id(), override_id);
  EXPECT_EQ(ov1[0].skill(), expert[1]);
  EXPECT_EQ(ov1[0].operator_id(), "alice");
  EXPECT_EQ(ov1[0].reason(), "operator knows best");
  const auto ov0 = StoredOverrides(rep.steps(0).decision_id());
  EXPECT_TRUE(ov0.empty()) << "an approval is not an override";
}

// The operator's side from the command line: approve, override, watch, and the stored
// commands, against the same stack.
TEST_F(ClosedLoop, SupervisedEpisodeFromTheCommandLine) {
  const auto& expert = sim::GetTask(kTask).expert_sequence;
  const std::string gw = stack_->Address("gateway"), st = stack_->Address("store");
  auto req = Request(v1::EPISODE_MODE_SUPERVISED);
  req.set_max_steps(2);
  req.set_episode_id("supervised-cli");
  grpc::ClientContext watch_ctx;
  std::vector<std::string> outputs;
  std::vector<int> codes;
  std::thread op([&] {
    auto reader = gateway_->WatchEpisode(&watch_ctx, WatchEverythingKept());
    v1::WatchEpisodeResponse item;
    while (reader->Read(&item)) {
      const v1::EpisodeEvent& ev = item.event();
      if (ev.episode_id() != "supervised-cli") continue;
      if (ev.kind() == v1::EPISODE_EVENT_AWAITING_APPROVAL) {
        auto [code, out] =
            ev.step() == 0
                ? Ctree({"episode", "approve", "supervised-cli", "--gateway", gw, "--decision", ev.decision_id(),
                         "--operator", "carol"})
                : Ctree({"episode", "override", "supervised-cli", "--gateway", gw, "--skill", expert[1], "--reason",
                         "from the shell", "--operator", "carol"});
        codes.push_back(code);
        outputs.push_back(out);
      } else if (ev.kind() == v1::EPISODE_EVENT_ENDED) {
        break;
      }
    }
  });
  const v1::EpisodeReport rep = Run(req);
  watch_ctx.TryCancel();
  op.join();
  ASSERT_EQ(codes.size(), 2u) << rep.end_reason();
  EXPECT_EQ(codes[0], 0) << outputs[0];
  EXPECT_THAT(outputs[0], HasSubstr("approved decision " + rep.steps(0).decision_id()));
  EXPECT_EQ(codes[1], 0) << outputs[1];
  EXPECT_THAT(outputs[1], HasSubstr("stored: executing " + expert[1]));
  ASSERT_EQ(rep.steps_size(), 2);
  EXPECT_TRUE(rep.steps(1).overridden());

  // The stored commands, as the operator audits them.
  auto [code, out] = Ctree({"episode", "commands", "supervised-cli", "--store", st});
  EXPECT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("2 command(s)"));
  EXPECT_THAT(out, HasSubstr(rep.steps(1).command_id()));
  EXPECT_THAT(out, HasSubstr(rep.steps(1).decision_id()));
  // The event history replays and ends with the episode.
  std::tie(code, out) = Ctree({"episode", "watch", "supervised-cli", "--gateway", gw, "--timeout", "20"});
  EXPECT_EQ(code, 0) << out;
  for (const char* kind : {"started", "awaiting_approval", "approved", "override", "ended"})
    EXPECT_THAT(out, HasSubstr(kind)) << out;
  // The report, from the gateway, and from the store when the gateway cannot answer.
  std::tie(code, out) = Ctree({"episode", "report", "supervised-cli", "--gateway", gw, "--store", st});
  EXPECT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("step limit (2) reached"));
  std::tie(code, out) = Ctree({"episode", "report", "supervised-cli", "--gateway", "127.0.0.1:1", "--store", st,
                               "--deadline-ms", "2000"});
  EXPECT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("(from the store"));
  EXPECT_THAT(out, HasSubstr("step limit (2) reached"));
  // Bad input names the problem, with a non-zero exit.
  std::tie(code, out) = Ctree({"episode", "approve", "no-such-episode", "--gateway", gw});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("no-such-episode"));
  std::tie(code, out) = Ctree({"episode", "override", "supervised-cli", "--gateway", gw});
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("--skill"));
}

// The task's concept set stored and frozen (the labeler labels only a reviewed set), then one
// labelling job against the simulated VLM endpoint the controller's log names, watched to its end.
void LabelThroughTheLabeler(v1::StoreService::StubInterface* store, const std::string& labeler_address,
                            const std::string& controller_log) {
  std::string base_url;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (base_url.empty() && std::chrono::steady_clock::now() < until) {
    const std::string log = util::ReadFile(controller_log).value_or("");
    const size_t at = log.find("\"base_url\":\"");
    if (at != std::string::npos) base_url = log.substr(at + 12, log.find('"', at + 12) - at - 12);
    if (base_url.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_FALSE(base_url.empty()) << "no vlm_endpoint in " << controller_log;
  v1::GetConceptSetRequest get;
  get.set_task(kTask);
  v1::GetConceptSetResponse have;
  grpc::ClientContext c0;
  SetDeadline(&c0, 5000);
  if (!store->GetConceptSet(&c0, get, &have).ok()) {
    v1::PutConceptSetRequest put;
    put.mutable_concept_set()->set_task(kTask);
    for (const std::string& name : sim::GetTask(kTask).concepts) put.mutable_concept_set()->add_concepts()->set_name(name);
    grpc::ClientContext c1;
    SetDeadline(&c1, 5000);
    v1::PutConceptSetResponse stored;
    ASSERT_TRUE(store->PutConceptSet(&c1, put, &stored).ok());
    have.mutable_concept_set()->set_version(stored.concept_set().version());
  }
  if (!have.concept_set().frozen()) {
    v1::FreezeConceptSetRequest fr;
    fr.set_task(kTask);
    fr.set_version(have.concept_set().version());
    v1::FreezeConceptSetResponse frozen;
    grpc::ClientContext c2;
    SetDeadline(&c2, 5000);
    ASSERT_TRUE(store->FreezeConceptSet(&c2, fr, &frozen).ok());
  }
  auto labeler = v1::LabelerService::NewStub(MakeChannel(labeler_address));
  v1::StartLabelingRequest req;
  req.set_task(kTask);
  req.set_annotator("sim-vlm");
  req.mutable_endpoint()->set_base_url(base_url);
  req.mutable_endpoint()->set_model("sim-vlm-v1");
  req.set_requests_per_second(50);
  v1::StartLabelingResponse started;
  grpc::ClientContext c3;
  SetDeadline(&c3, 5000);
  const grpc::Status st = labeler->StartLabeling(&c3, req, &started);
  ASSERT_TRUE(st.ok()) << st.error_message();
  v1::WatchLabelingRequest w;
  w.set_job_id(started.job().job_id());
  grpc::ClientContext c4;
  SetDeadline(&c4, 60000);
  auto reader = labeler->WatchLabeling(&c4, w);
  v1::WatchLabelingResponse item;
  v1::LabelingJob last = started.job();
  while (reader->Read(&item)) last = item.job();
  EXPECT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last.state(), v1::LABELING_STATE_SUCCEEDED) << last.error();
  EXPECT_EQ(last.windows_failed(), 0);
  EXPECT_GT(last.windows_labelled(), 0);
}

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(ClosedLoop, RecordModeRecordsATrainingEpisode) {
  // JPEG frames on the wire, as a real camera sends them; no policy involved.
  StartController("panda-rec", "none", 0, "jpeg");
  const auto& expert = sim::GetTask(kTask).expert_sequence;
  auto req = Request(v1::EPISODE_MODE_RECORD, "panda-rec");
  req.set_split("train");
  const v1::EpisodeReport rep = Run(req);
  ASSERT_EQ(rep.steps_size(), static_cast<int>(expert.size())) << rep.end_reason();
  EXPECT_TRUE(rep.completed());
  for (int i = 0; i < rep.steps_size(); ++i) {
    EXPECT_TRUE(rep.steps(i).decision_id().empty());
    EXPECT_EQ(rep.steps(i).executed_skill(), expert[i]);
    EXPECT_EQ(rep.steps(i).command_state(), v1::COMMAND_STATE_SUCCEEDED);
  }
  EXPECT_TRUE(Audit(rep.episode_id()).empty()) << "no decisions in record mode";
  ExpectStoredCommandsMatch(rep);  // the commands are stored, with no decision
  ExpectStoredReportMatches(rep);
  v1::ListEpisodesRequest lr;
  lr.set_task(kTask);
  lr.set_split("train");
  v1::ListEpisodesResponse eps;
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 5000);
  ASSERT_TRUE(store_->ListEpisodes(&ctx, lr, &eps).ok());
  ASSERT_EQ(eps.episodes_size(), 1) << "the trainer's default selection finds it";
  EXPECT_EQ(eps.episodes(0).episode_id(), rep.episode_id());
  ASSERT_EQ(eps.episodes(0).steps_size(), static_cast<int>(expert.size()));
  // Decision frames (window index 0) of every step, stored from JPEG and preprocessed.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  std::map<int, v1::Frame> first;
  do {
    first.clear();
    v1::ListFramesRequest fr;
    fr.set_episode_id(rep.episode_id());
    fr.set_decision_frames_only(true);
    grpc::ClientContext c2;
    SetDeadline(&c2, 20000);
    auto reader = store_->ListFrames(&c2, fr);
    v1::ListFramesResponse item;
    while (reader->Read(&item)) {
      const v1::Frame& f = item.frame();
      first[f.step()] = f;
    }
    EXPECT_TRUE(reader->Finish().ok());
    if (first.size() == expert.size()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  } while (std::chrono::steady_clock::now() < until);
  ASSERT_EQ(first.size(), expert.size());
  for (const auto& [step, f] : first) {
    EXPECT_EQ(f.window_index(), 0);
    EXPECT_EQ(f.robot_id(), "panda-rec");
    EXPECT_EQ(f.crop().side(), 720) << "centre crop of the 1280x720 camera frame";
  }

  // The labels come the way a lab's do: the labeler service asks the cell's simulated VLM over
  // its OpenAI-compatible endpoint (the URL is in the controller's log) about each window.
  LabelThroughTheLabeler(store_, stack_->Address("labeler"), stack_->data_dir() + "/sim_controller_panda-rec.log");

  // The simulated VLM labelled every stored frame of every window: frame 0 answered,
  // frames 1..49 copied from it (paper App. A.2), under the annotator training uses.
  const int num_concepts = sim::GetTask(kTask).num_concepts();
  std::map<int64_t, std::vector<const v1::Label*>> by_frame;
  v1::ListLabelsResponse labels;
  const auto label_until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  int64_t stored_frames = 0;
  do {
    by_frame.clear();
    {
      v1::ListLabelsRequest lq;
      lq.set_episode_id(rep.episode_id());
      lq.set_annotator("sim-vlm");
      grpc::ClientContext c3;
      SetDeadline(&c3, 10000);
      ASSERT_TRUE(store_->ListLabels(&c3, lq, &labels).ok());
    }
    for (const auto& l : labels.labels()) by_frame[l.frame_id()].push_back(&l);
    v1::ListFramesRequest fr;
    fr.set_episode_id(rep.episode_id());
    grpc::ClientContext c4;
    SetDeadline(&c4, 20000);
    auto reader = store_->ListFrames(&c4, fr);
    v1::ListFramesResponse item;
    stored_frames = 0;
    while (reader->Read(&item)) ++stored_frames;
    EXPECT_TRUE(reader->Finish().ok());
    if (stored_frames > 0 && static_cast<int64_t>(by_frame.size()) == stored_frames &&
        stored_frames == static_cast<int64_t>(expert.size()) * sim::kWindowFrames)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  } while (std::chrono::steady_clock::now() < label_until);
  EXPECT_EQ(stored_frames, static_cast<int64_t>(expert.size()) * sim::kWindowFrames);
  ASSERT_EQ(static_cast<int64_t>(by_frame.size()), stored_frames) << "every stored frame is labelled";
  int answered = 0;
  for (const auto& [frame_id, ls] : by_frame) {
    EXPECT_EQ(static_cast<int>(ls.size()), num_concepts) << "frame " << frame_id;
    answered += !ls.front()->copied_from_window_start();
    for (const auto* l : ls) {
      EXPECT_TRUE(l->value() == 0 || l->value() == 1);
      EXPECT_EQ(l->model(), "sim-vlm-v1");
    }
  }
  EXPECT_EQ(answered, static_cast<int>(expert.size())) << "one VLM answer per window";
}

TEST_F(ClosedLoop, FaultsStopTheEpisode) {
  // A skill that aborts halfway: the episode ends, the reason is kept, nothing follows.
  StartController("panda-abort", "abort_skill", 1);
  v1::EpisodeReport rep = Run(Request(v1::EPISODE_MODE_EVALUATION, "panda-abort"));
  ASSERT_EQ(rep.steps_size(), 2) << rep.end_reason();
  EXPECT_EQ(rep.steps(0).command_state(), v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_EQ(rep.steps(1).command_state(), v1::COMMAND_STATE_ABORTED);
  EXPECT_THAT(rep.steps(1).reason(), HasSubstr("fault injection: abort_skill at step 1"));
  EXPECT_THAT(rep.end_reason(), HasSubstr("aborted"));
  EXPECT_EQ(Result(rep.steps(1).command_id()).state(), v1::COMMAND_STATE_ABORTED);
  {
    const auto rows = StoredCommands(rep.episode_id());
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_EQ(rows[1].state(), v1::COMMAND_STATE_ABORTED);
    EXPECT_THAT(rows[1].reason(), HasSubstr("fault injection: abort_skill at step 1")) << "the reason is stored";
  }

  // The camera dies after step 0: no fresh frame, so no second command.
  StartController("panda-blind", "drop_stream", 0);
  rep = Run(Request(v1::EPISODE_MODE_EVALUATION, "panda-blind"));
  ASSERT_EQ(rep.steps_size(), 1) << rep.end_reason();
  EXPECT_EQ(rep.steps(0).command_state(), v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_THAT(rep.end_reason(), HasSubstr("no fresh frame"));
  EXPECT_EQ(Audit(rep.episode_id()).size(), 1u);
}

}  // namespace
}  // namespace concepttree::closed_loop_test
