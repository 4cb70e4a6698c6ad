// The closed loop on real processes: store, ingest, concept, policy and gateway services
// and the simulated controller (camera → ingest → concept → policy → gateway → controller),
// one short episode per mode, asserted from the store's records (episode, frames,
// decisions with expected skills, the override) and the gateway's command results.
//
// The model is trained in the test on the simulated cell's own camera path (SimCell →
// wire frame → PrepareFrame → classic encoder), for the scene the controller then runs:
// this test checks the plumbing, not generalisation.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <map>
#include <utility>
#include <thread>

#include "common/encoder/encoder.h"
#include "common/pipeline/concept_tree.h"
#include "common/pipeline/frames.h"
#include "common/sim/task.h"
#include "common/store/store.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "services/sim_controller/sim_cell.h"
#include "tests/services/local_stack.h"

namespace concepttree {
namespace {

using ::testing::HasSubstr;
using services::MakeChannel;
using services::SetDeadline;

constexpr char kTask[] = "heat-bread";
constexpr uint64_t kSeed = 11;
constexpr char kRobot[] = "panda-sim";

// Every event the gateway still keeps, not "from now on" (what after_sequence = 0 means
// when no episode is named): a watcher whose stream comes up after the episode started
// still sees all of it, so no test has to wait for the stream first. Events of other
// episodes are skipped by episode id.
v1::WatchEpisodeRequest WatchEverythingKept() {
  v1::WatchEpisodeRequest r;
  r.set_after_sequence(1);
  return r;
}
const simctl::WireFormat kWire{simctl::FrameEncoding::kRaw, 90};

// ---- processes ----

struct Child {
  pid_t pid = 0;
  std::string log;
};

Child Spawn(const std::vector<std::string>& args, const std::string& log) {
  Child c;
  c.log = log;
  c.pid = fork();
  if (c.pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return c;
}

void Terminate(Child* c) {
  if (c->pid <= 0) return;
  kill(c->pid, SIGTERM);
  for (int i = 0; i < 500; ++i) {
    if (waitpid(c->pid, nullptr, WNOHANG) == c->pid) {
      c->pid = 0;
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(c->pid, SIGKILL);
  waitpid(c->pid, nullptr, 0);
  c->pid = 0;
}

std::string Tail(const std::string& path) {
  auto t = util::ReadFile(path);
  if (!t.ok()) return "(no log)";
  return t->size() > 4000 ? t->substr(t->size() - 4000) : *t;
}

// Runs ctree with `args`; the exit code and what it printed (stdout and stderr).
std::pair<int, std::string> Ctree(const std::vector<std::string>& args) {
  std::string cmd = "'" + testing::BinaryDir() + "/ctree'";
  for (const auto& a : args) cmd += " '" + a + "'";
  cmd += " 2>&1";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// ---- the model ----

// The expert episode of (test split, kSeed) through the controller's camera path; every
// 5th frame of each window, labelled with the concept truth of the window's decision frame.
absl::StatusOr<v1::ModelFile> TrainOnTheCell() {
  ASSIGN_OR_RETURN(std::unique_ptr<encoder::Encoder> enc, encoder::CreateEncoder({}));
  const sim::TaskSpec& spec = sim::GetTask(kTask);
  std::map<int, std::vector<std::vector<float>>> features;
  absl::Status sink_error;
  simctl::SimCellOptions o;
  o.task = kTask;
  o.split = sim::Split::kTest;
  o.seed = kSeed;
  o.fps = 1e5;
  o.idle_fps = 0;
  ASSIGN_OR_RETURN(auto cell, simctl::SimCell::Create(o, [&](simctl::CameraFrame f) {
                     if (f.episode_id.empty() || f.window_index % 5 != 0 || !sink_error.ok()) return;
                     auto wire = simctl::ToWireFrame(f, kRobot, "side", kWire);
                     if (!wire.ok()) return void(sink_error = wire.status());
                     auto prepared = pipeline::PrepareFrame(*wire);
                     if (!prepared.ok()) return void(sink_error = prepared.status());
                     auto h = enc->Encode(prepared->image);
                     if (!h.ok()) return void(sink_error = h.status());
                     features[f.step].push_back(h->values);
                   }));
  v1::EpisodeBegin b;
  b.set_episode_id("train");
  b.set_task(kTask);
  b.set_seed(kSeed);
  if (!cell->BeginEpisode(b).ok()) return absl::InternalError("cell refused the episode");
  pipeline::EpisodeData ep;
  ep.episode_id = "train";
  for (int k = 0; k < spec.num_steps(); ++k) {
    const sim::ConceptTruth truth = cell->DecisionTruth();
    v1::SkillCommand c;
    c.set_command_id("t" + std::to_string(k));
    c.set_skill(spec.expert_sequence[k]);
    c.set_step(k);
    c.set_episode_id("train");
    const simctl::SkillOutcome out = cell->Execute(c, [] { return std::string(); }, [](double) {});
    if (out.state != v1::COMMAND_STATE_SUCCEEDED) return absl::InternalError(out.reason);
    RETURN_IF_ERROR(sink_error);
    const auto& rows = features[k];
    pipeline::WindowData w;
    w.skill = spec.expert_sequence[k];
    w.features.resize(static_cast<int64_t>(rows.size()), enc->dim());
    w.labels.resize(static_cast<int64_t>(rows.size()), spec.num_concepts());
    for (size_t i = 0; i < rows.size(); ++i) {
      for (int j = 0; j < enc->dim(); ++j) w.features(static_cast<int64_t>(i), j) = rows[i][j];
      for (int m = 0; m < spec.num_concepts(); ++m) w.labels(static_cast<int64_t>(i), m) = truth.value[m];
    }
    ep.windows.push_back(std::move(w));
  }
  pipeline::TrainOptions to;
  to.lambda = spec.skill_loss_weight;
  to.steps = 300;
  to.history = true;
  to.seed = 0;
  return pipeline::TrainConceptTree({ep}, spec.concepts, kTask, pipeline::DescribeEncoder(*enc, {}), to);
}

// ---- the fixture: one stack and one simulated controller per test process ----

class ClosedLoop : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto s = testing::LocalStack::Start({"store", "ingest", "concept", "policy", "gateway"});
    ASSERT_TRUE(s.ok()) << s.status();
    stack_ = s->release();
    store_ = v1::StoreService::NewStub(MakeChannel(stack_->Address("store"))).release();
    gateway_ = v1::GatewayService::NewStub(MakeChannel(stack_->Address("gateway"))).release();

    const sim::TaskSpec& spec = sim::GetTask(kTask);
    v1::SkillLibrary lib;
    lib.set_task(kTask);
    for (const auto& name : spec.skills) {
      auto* sk = lib.add_skills();
      sk->set_name(name);
      auto call = sim::ParseSkill(name);
      ASSERT_TRUE(call.ok());
      sk->set_verb(call->verb);
      for (const auto& a : call->args) sk->add_args(a);
    }
    for (const auto& s : spec.expert_sequence) lib.add_expert_sequence(s);
    {
      grpc::ClientContext ctx;
      SetDeadline(&ctx, 10000);
      v1::SkillLibrary out;
      const grpc::Status st = store_->PutSkillLibrary(&ctx, lib, &out);
      ASSERT_TRUE(st.ok()) << st.error_message();
    }
    auto model = TrainOnTheCell();
    ASSERT_TRUE(model.ok()) << model.status();
    {
      v1::PutModelRequest req;
      req.mutable_info()->set_task(kTask);
      *req.mutable_model() = *model;
      req.set_activate(true);
      grpc::ClientContext ctx;
      SetDeadline(&ctx, 30000);
      v1::ModelInfo info;
      const grpc::Status st = store_->PutModel(&ctx, req, &info);
      ASSERT_TRUE(st.ok()) << st.error_message();
      model_version_ = new std::string(info.model_version());
    }
    sims_ = new std::vector<Child>;
    StartController(kRobot, "none", 0);
  }

  static void TearDownTestSuite() {
    if (sims_)
      for (auto& c : *sims_) Terminate(&c);
    delete sims_;
    delete store_;
    delete gateway_;
    delete model_version_;
    const std::string data_dir = stack_ ? stack_->data_dir() : "";
    delete stack_;
    sims_ = nullptr;
    stack_ = nullptr;
    // Keep the logs and the database of a failed run (or with CT_KEEP_TEST_DATA=1) for a
    // look; drop a passing one's.
    const bool keep = std::getenv("CT_KEEP_TEST_DATA") != nullptr || ::testing::UnitTest::GetInstance()->Failed();
    if (!data_dir.empty() && !keep) std::filesystem::remove_all(data_dir);
    if (keep) std::printf("test data kept in %s\n", data_dir.c_str());
  }

  static void StartController(const std::string& robot, const std::string& fault, int fault_step,
                              const std::string& encoding = "raw") {
    const std::string log = stack_->data_dir() + "/sim_controller_" + robot + ".log";
    // Resting frames only every 4 s: the decision frame is then the one the cell reports
    // (frame 0 of the window), whose pixels the model was trained on.
    sims_->push_back(Spawn({testing::BinaryDir() + "/sim_controller", "--gateway", stack_->Address("gateway"),
                            "--ingest", stack_->Address("ingest"), "--robot", robot, "--task", kTask, "--seed",
                            std::to_string(kSeed), "--split", "test", "--fps", "100", "--idle_fps", "0.25",
                            "--encoding", encoding, "--heartbeat_ms", "500", "--fault", fault, "--fault_step",
                            std::to_string(fault_step), "--store", stack_->Address("store")},
                           log));
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (!Connected(robot)) {
      ASSERT_LT(std::chrono::steady_clock::now(), until) << "sim_controller did not connect:\n" << Tail(log);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }

  static bool Connected(const std::string& robot) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2000);
    v1::ListRobotsResponse r;
    if (!gateway_->ListRobots(&ctx, {}, &r).ok()) return false;
    for (const auto& info : r.robots())
      if (info.robot_id() == robot) return info.connected();
    return false;
  }

  static v1::RunEpisodeRequest Request(v1::EpisodeMode mode, const std::string& robot = kRobot) {
    v1::RunEpisodeRequest req;
    req.set_task(kTask);
    req.set_robot_id(robot);
    req.set_mode(mode);
    req.set_seed(kSeed);
    // Two shared cores: generous limits so that a busy machine does not fail the test.
    req.set_max_frame_age_ms(10000);
    req.set_command_timeout_ms(30000);
    return req;
  }

  static v1::EpisodeReport Run(const v1::RunEpisodeRequest& req) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 120000);
    v1::EpisodeReport rep;
    const grpc::Status st = gateway_->RunEpisode(&ctx, req, &rep);
    EXPECT_TRUE(st.ok()) << st.error_message() << "\ngateway log:\n" << Tail(stack_->data_dir() + "/gateway.log");
    return rep;
  }

  static std::vector<v1::Decision> Audit(const std::string& episode_id, bool mismatch_only = false) {
    v1::AuditRequest ar;
    ar.set_episode_id(episode_id);
    ar.set_mismatch_only(mismatch_only);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    auto reader = store_->Audit(&ctx, ar);
    std::vector<v1::Decision> out;
    v1::AuditPage page;
    while (reader->Read(&page))
      for (const auto& d : page.decisions()) out.push_back(d);
    EXPECT_TRUE(reader->Finish().ok());
    return out;
  }

  static v1::CommandResult Result(const std::string& command_id) {
    v1::GetResultRequest req;
    req.set_command_id(command_id);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::CommandResult r;
    EXPECT_TRUE(gateway_->GetResult(&ctx, req, &r).ok());
    return r;
  }

  static std::vector<v1::CommandResult> StoredCommands(const std::string& episode_id) {
    v1::ListCommandsRequest req;
    req.set_episode_id(episode_id);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ListCommandsResponse resp;
    const grpc::Status st = store_->ListCommands(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return {resp.commands().begin(), resp.commands().end()};
  }

  static std::vector<v1::Override> StoredOverrides(const std::string& decision_id) {
    v1::ListOverridesRequest req;
    req.set_decision_id(decision_id);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ListOverridesResponse resp;
    const grpc::Status st = store_->ListOverrides(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return {resp.overrides().begin(), resp.overrides().end()};
  }

  // The store holds one command row per step of the report: the command that was sent (same
  // id, final state, skill, decision) or the refusal to send one (REJECTED with the reason).
  static void ExpectStoredCommandsMatch(const v1::EpisodeReport& rep) {
    const auto rows = StoredCommands(rep.episode_id());
    ASSERT_EQ(static_cast<int>(rows.size()), rep.steps_size());
    for (int i = 0; i < rep.steps_size(); ++i) {
      const auto& s = rep.steps(i);
      const auto& c = rows[i];
      EXPECT_EQ(c.step(), s.step());
      if (!s.command_id().empty()) {
        EXPECT_EQ(c.command_id(), s.command_id());
      }
      EXPECT_EQ(c.state(), s.command_state()) << "step " << i;
      EXPECT_EQ(c.decision_id(), s.decision_id());
      EXPECT_EQ(c.robot_id(), rep.robot_id());
      EXPECT_EQ(c.skill(), s.executed_skill().empty() ? s.predicted_skill() : s.executed_skill());
      EXPECT_TRUE(c.has_sent());
      EXPECT_TRUE(c.has_ended()) << "only final states are stored by the gateway";
      if (c.state() != v1::COMMAND_STATE_SUCCEEDED) {
        EXPECT_FALSE(c.reason().empty()) << "step " << i;
      }
    }
  }

  // Decisions match the report step for step; commands carry their decision.
  static void ExpectRecordsMatch(const v1::EpisodeReport& rep) {
    for (const auto& s : rep.steps())
      std::printf("step %d predicted %s executed %s state %d frame %lld age %.0f ms\n", s.step(),
                  s.predicted_skill().c_str(), s.executed_skill().c_str(), s.command_state(),
                  static_cast<long long>(s.frame_id()), s.frame_age_ms());
    const auto decisions = Audit(rep.episode_id());
    ASSERT_EQ(static_cast<int>(decisions.size()), rep.steps_size());
    int64_t last_sequence = 0;
    for (int i = 0; i < rep.steps_size(); ++i) {
      const auto& s = rep.steps(i);
      const auto& d = decisions[i];
      EXPECT_EQ(d.decision_id(), s.decision_id());
      EXPECT_EQ(d.step(), i);
      EXPECT_EQ(d.episode_id(), rep.episode_id());
      EXPECT_EQ(d.robot_id(), rep.robot_id());
      EXPECT_EQ(d.skill(), s.predicted_skill());
      EXPECT_EQ(d.model_version(), *model_version_);
      EXPECT_GT(d.path().steps_size(), 0);
      EXPECT_GT(d.frame_id(), 0) << "the decision links to its stored frame";
      EXPECT_EQ(d.frame_id(), s.frame_id());
      if (s.command_id().empty()) continue;
      const v1::CommandResult r = Result(s.command_id());
      EXPECT_EQ(r.state(), s.command_state());
      EXPECT_EQ(r.decision_id(), s.decision_id());
      EXPECT_EQ(r.skill(), s.executed_skill());
      EXPECT_EQ(r.episode_id(), rep.episode_id());
      EXPECT_GT(r.sequence(), last_sequence);
      last_sequence = r.sequence();
    }
    ExpectStoredCommandsMatch(rep);
    ExpectStoredReportMatches(rep);
  }

  // The store keeps the episode's final report, identical to the one RunEpisode returned.
  static void ExpectStoredReportMatches(const v1::EpisodeReport& rep) {
    v1::GetEpisodeReportRequest req;
    req.set_episode_id(rep.episode_id());
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::EpisodeReport stored;
    const grpc::Status st = store_->GetEpisodeReport(&ctx, req, &stored);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(stored.SerializeAsString(), rep.SerializeAsString()) << stored.ShortDebugString();
  }

  static testing::LocalStack* stack_;
  static v1::StoreService::Stub* store_;
  static v1::GatewayService::Stub* gateway_;
  static std::string* model_version_;
  static std::vector<Child>* sims_;
};
testing::LocalStack* ClosedLoop::stack_ = nullptr;
v1::StoreService::Stub* ClosedLoop::store_ = nullptr;
v1::GatewayService::Stub* ClosedLoop::gateway_ = nullptr;
std::string* ClosedLoop::model_version_ = nullptr;
std::vector<Child>* ClosedLoop::sims_ = nullptr;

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
    v1::Episode e;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    ASSERT_TRUE(store_->GetEpisode(&ctx, gr, &e).ok());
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
    v1::Frame f;
    while (reader->Read(&f)) {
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
    v1::EpisodeEvent ev;
    while (reader->Read(&ev)) {
      if (ev.episode_id() != "supervised-1") continue;
      if (ev.kind() == "awaiting_approval" && ev.step() == 0) {
        v1::ApproveRequest ap;
        ap.set_episode_id("supervised-1");
        ap.set_decision_id(ev.decision_id());
        ap.set_operator_id("alice");
        v1::ApproveResponse resp;
        grpc::ClientContext c;
        SetDeadline(&c, 5000);
        const grpc::Status st = gateway_->Approve(&c, ap, &resp);
        if (!st.ok()) operator_errors.push_back(st.error_message());
      } else if (ev.kind() == "awaiting_approval" && ev.step() == 1) {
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
      } else if (ev.kind() == "ended") {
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
    v1::EpisodeEvent ev;
    while (reader->Read(&ev)) {
      if (ev.episode_id() != "supervised-cli") continue;
      if (ev.kind() == "awaiting_approval") {
        auto [code, out] =
            ev.step() == 0
                ? Ctree({"episode", "approve", "supervised-cli", "--gateway", gw, "--decision", ev.decision_id(),
                         "--operator", "carol"})
                : Ctree({"episode", "override", "supervised-cli", "--gateway", gw, "--skill", expert[1], "--reason",
                         "from the shell", "--operator", "carol"});
        codes.push_back(code);
        outputs.push_back(out);
      } else if (ev.kind() == "ended") {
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
    v1::Frame f;
    while (reader->Read(&f)) first[f.step()] = f;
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
    v1::Frame f;
    stored_frames = 0;
    while (reader->Read(&f)) ++stored_frames;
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
}  // namespace concepttree
