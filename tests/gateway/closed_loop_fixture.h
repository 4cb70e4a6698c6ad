// The closed-loop fixture: one stack of real service processes, a model trained on the
// simulated cell's own camera path, and one simulated controller per test process (each test
// case runs in its own process under CTest). gateway_closed_loop_test runs it plaintext,
// gateway_tls_test with mutual TLS.
#pragma once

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
#include "common/pipeline/encoder_record.h"
#include "common/pipeline/frames.h"
#include "common/sim/task.h"
#include "common/store/store.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "services/sim_controller/sim_cell.h"
#include "tests/services/local_stack.h"


namespace concepttree::closed_loop_test {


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
inline v1::WatchEpisodeRequest WatchEverythingKept() {
  v1::WatchEpisodeRequest r;
  r.set_after_sequence(1);
  return r;
}
inline const simctl::WireFormat kWire{simctl::FrameEncoding::kRaw, 90};

// ---- processes ----

struct Child {
  pid_t pid = 0;
  std::string log;
};

inline Child Spawn(const std::vector<std::string>& args, const std::string& log) {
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

inline void Terminate(Child* c) {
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

inline std::string Tail(const std::string& path) {
  auto t = util::ReadFile(path);
  if (!t.ok()) return "(no log)";
  return t->size() > 4000 ? t->substr(t->size() - 4000) : *t;
}

// Runs ctree with `args`; the exit code and what it printed (stdout and stderr).
inline std::pair<int, std::string> Ctree(const std::vector<std::string>& args) { return testing::RunCtree(args); }

// ---- the model ----

// The expert episode of (test split, kSeed) through the controller's camera path; every
// 5th frame of each window, labelled with the concept truth of the window's decision frame.
inline absl::StatusOr<v1::ModelFile> TrainOnTheCell() {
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
  static void SetUpTestSuite() { SetUpStack(""); }

  // With `tls_dir` every service, the controller and this test's own calls (the operator's
  // certificate) use mutual TLS.
  static void SetUpStack(const std::string& tls_dir) {
    tls_dir_ = new std::string(tls_dir);
    if (!tls_dir.empty()) {
      auto op = services::LoadTlsDir(tls_dir, "operator");
      ASSERT_TRUE(op.ok()) << op.status();
      services::SetClientSecurity(*op);
    }
    auto s = testing::LocalStack::Start({"store", "ingest", "concept", "policy", "gateway", "labeler"}, "", tls_dir);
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
      v1::PutSkillLibraryRequest put;
      *put.mutable_library() = lib;
      v1::PutSkillLibraryResponse out;
      const grpc::Status st = store_->PutSkillLibrary(&ctx, put, &out);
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
      v1::PutModelResponse info;
      const grpc::Status st = store_->PutModel(&ctx, req, &info);
      ASSERT_TRUE(st.ok()) << st.error_message();
      model_version_ = new std::string(info.model().model_version());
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
    delete tls_dir_;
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
                              const std::string& encoding = "raw", const std::string& fps = "100") {
    const std::string log = stack_->data_dir() + "/sim_controller_" + robot + ".log";
    // Resting frames only every 4 s: the decision frame is then the one the cell reports
    // (frame 0 of the window), whose pixels the model was trained on.
    sims_->push_back(Spawn({testing::BinaryDir() + "/sim_controller", "--gateway", stack_->Address("gateway"),
                            "--ingest", stack_->Address("ingest"), "--robot", robot, "--task", kTask, "--seed",
                            std::to_string(kSeed), "--split", "test", "--fps", fps, "--idle_fps", "0.25",
                            "--encoding", encoding, "--heartbeat_ms", "500", "--fault", fault, "--fault_step",
                            std::to_string(fault_step), "--store", stack_->Address("store"), "--vlm_listen",
                            "127.0.0.1:0", "--tls_dir", *tls_dir_},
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
    v1::RunEpisodeResponse rep;
    const grpc::Status st = gateway_->RunEpisode(&ctx, req, &rep);
    EXPECT_TRUE(st.ok()) << st.error_message() << "\ngateway log:\n" << Tail(stack_->data_dir() + "/gateway.log");
    return rep.report();
  }

  static std::vector<v1::Decision> Audit(const std::string& episode_id, bool mismatch_only = false) {
    v1::AuditRequest ar;
    ar.set_episode_id(episode_id);
    ar.set_mismatch_only(mismatch_only);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 10000);
    auto reader = store_->Audit(&ctx, ar);
    std::vector<v1::Decision> out;
    v1::AuditResponse page;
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
    v1::GetResultResponse r;
    EXPECT_TRUE(gateway_->GetResult(&ctx, req, &r).ok());
    return r.result();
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
      // The gateway decides without waiting for the store; the store links the decision to
      // its frame when ingest stores it (by camera and sequence).
      EXPECT_GT(d.frame_id(), 0) << "the decision links to its stored frame";
      EXPECT_EQ(d.frame_sequence(), s.frame_sequence());
      if (s.frame_id() > 0) {
        EXPECT_EQ(d.frame_id(), s.frame_id());
      }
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
    v1::GetEpisodeReportResponse stored;
    const grpc::Status st = store_->GetEpisodeReport(&ctx, req, &stored);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(stored.report().SerializeAsString(), rep.SerializeAsString()) << stored.ShortDebugString();
  }

  inline static testing::LocalStack* stack_ = nullptr;
  inline static v1::StoreService::Stub* store_ = nullptr;
  inline static v1::GatewayService::Stub* gateway_ = nullptr;
  inline static std::string* model_version_ = nullptr;
  inline static std::vector<Child>* sims_ = nullptr;
  // scripts/make_certs.sh's directory when the stack runs mutual TLS, else empty.
  inline static std::string* tls_dir_ = nullptr;
};

}  // namespace concepttree::closed_loop_test
