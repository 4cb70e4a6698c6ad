// The gateway's gRPC surface in-process (fake store / ingest / policy behind it) with
// controllers over real streams: a second controller for the same robot is refused, a
// silent one is marked lost, and an e-stop latches: no command reaches the controller
// until ResetEStop. The controller side is the production ControllerClient with a fake
// robot backend.
#include <atomic>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "services/common/server.h"
#include "services/gateway/gateway_service.h"
#include "services/sim_controller/controller_client.h"
#include "tests/gateway/gateway_fakes.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;
using testing::FakePeers;
using testing::WaitFor;

// A robot whose skills take `execute_ms` or until stopped.
class FakeRobot : public simctl::RobotBackend {
 public:
  std::vector<std::string> Skills() const override { return {"open(box)", "move(ball, box)", "close(box)"}; }
  std::vector<std::string> Tasks() const override { return {"t"}; }
  std::string Description() const override { return "fake robot"; }
  bool AtObservationPose() const override { return !running_; }
  v1::EpisodeReady BeginEpisode(const v1::EpisodeBegin& b) override {
    v1::EpisodeReady r;
    r.set_episode_id(b.episode_id());
    r.set_ok(true);
    r.set_at_observation_pose(true);
    return r;
  }
  void EndEpisode(const v1::EpisodeEnd&) override {}
  simctl::SkillOutcome Execute(const v1::SkillCommand& c, const std::function<std::string()>& stop,
                               const std::function<void(double)>& progress) override {
    ++executed_;
    running_ = true;
    {
      std::lock_guard<std::mutex> lock(mu_);
      skills_.push_back(c.skill());
    }
    simctl::SkillOutcome o;
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(execute_ms);
    while (std::chrono::steady_clock::now() < until) {
      if (std::string why = stop(); !why.empty()) {
        o.state = v1::COMMAND_STATE_CANCELED;
        o.reason = why;
        o.at_observation_pose = false;
        running_ = false;
        return o;
      }
      progress(0.5);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    running_ = false;
    o.task_complete = c.skill() == "close(box)";
    return o;
  }
  void EStop(const std::string& reason) override {
    std::lock_guard<std::mutex> lock(mu_);
    estops_.push_back(reason);
  }
  int executed() const { return executed_; }
  std::vector<std::string> estops() {
    std::lock_guard<std::mutex> lock(mu_);
    return estops_;
  }
  std::atomic<int> execute_ms{20};

 private:
  std::atomic<bool> running_{false};
  std::atomic<int> executed_{0};
  std::mutex mu_;
  std::vector<std::string> skills_;
  std::vector<std::string> estops_;
};

// The real controller client for robot "r1" on a FakeRobot, running on its own thread until
// Stop (or the end of its scope).
class Controller {
 public:
  Controller(const std::string& gateway_address, FakeRobot* robot)
      : client_(Options(gateway_address), robot), thread_([this] { (void)client_.Run(); }) {}
  ~Controller() { Stop(); }
  void Stop() {
    client_.Stop();
    if (thread_.joinable()) thread_.join();
  }

 private:
  static simctl::ControllerClientOptions Options(const std::string& gateway_address) {
    simctl::ControllerClientOptions co;
    co.gateway_address = gateway_address;
    co.robot_id = "r1";
    co.heartbeat_ms = 100;  // generous: the CI machine is loaded
    return co;
  }
  simctl::ControllerClient client_;
  std::thread thread_;
};

class GatewayService : public ::testing::Test {
 protected:
  void SetUp() override {
    GatewayOptions go;
    go.heartbeat_ms = 50;
    go.lost_after_heartbeats = 3;
    go.min_lost_after_ms = 0;
    go.frame_wait_ms = 1000;
    go.stored_frame_wait_ms = 50;
    core_ = std::make_unique<GatewayCore>(go, peers_.Make());
    impl_ = std::make_unique<GatewayServiceImpl>(core_.get());
    ServerOptions so;
    so.name = "gateway-test";
    so.listen_address = "127.0.0.1:0";
    so.log_requests = false;
    auto host = ServiceHost::BuildAndStart(so, {impl_.get()});
    ASSERT_TRUE(host.ok()) << host.status();
    host_ = std::move(*host);
    stub_ = v1::GatewayService::NewStub(MakeChannel(host_->address()));
  }
  void TearDown() override {
    core_->Shutdown();
    host_->Shutdown();
  }

  using Stream = grpc::ClientReaderWriter<v1::ControllerSessionRequest, v1::ControllerSessionResponse>;
  static v1::ControllerSessionRequest Register(const std::string& robot, int heartbeat_ms = 50) {
    v1::ControllerSessionRequest m;
    m.mutable_register_()->set_robot_id(robot);
    m.mutable_register_()->add_skills("open(box)");
    m.mutable_register_()->set_heartbeat_ms(heartbeat_ms);
    return m;
  }

  bool Connected(const std::string& robot) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2000);
    v1::ListRobotsResponse r;
    if (!stub_->ListRobots(&ctx, {}, &r).ok()) return false;
    for (const auto& info : r.robots())
      if (info.robot_id() == robot) return info.connected();
    return false;
  }

  v1::EpisodeReport Run(v1::EpisodeMode mode, grpc::Status* status) {
    v1::RunEpisodeRequest req;
    req.set_task("t");
    req.set_robot_id("r1");
    req.set_mode(mode);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 20000);
    v1::RunEpisodeResponse rep;
    *status = stub_->RunEpisode(&ctx, req, &rep);
    return rep.report();
  }

  FakePeers peers_;
  std::unique_ptr<GatewayCore> core_;
  std::unique_ptr<GatewayServiceImpl> impl_;
  std::unique_ptr<ServiceHost> host_;
  std::unique_ptr<v1::GatewayService::Stub> stub_;
};

TEST_F(GatewayService, SecondControllerForTheSameRobotIsRefused) {
  grpc::ClientContext c1;
  auto s1 = stub_->ControllerSession(&c1);
  ASSERT_TRUE(s1->Write(Register("r1", 1000)));
  v1::ControllerSessionResponse in;
  ASSERT_TRUE(s1->Read(&in));
  ASSERT_TRUE(in.has_accepted());
  EXPECT_FALSE(in.accepted().session_id().empty());
  EXPECT_EQ(in.accepted().heartbeat_ms(), 50);

  grpc::ClientContext c2;
  auto s2 = stub_->ControllerSession(&c2);
  ASSERT_TRUE(s2->Write(Register("r1", 1000)));
  EXPECT_FALSE(s2->Read(&in)) << "the second session gets no message";
  const grpc::Status st2 = s2->Finish();
  EXPECT_EQ(st2.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_THAT(st2.error_message(), HasSubstr("robot 'r1' already has a controller session"));

  // The first one is untouched; once it closes, the robot id is free again.
  EXPECT_TRUE(Connected("r1"));
  s1->WritesDone();
  while (s1->Read(&in)) {
  }
  EXPECT_TRUE(s1->Finish().ok());
  ASSERT_TRUE(WaitFor([&] { return !Connected("r1"); }));
  grpc::ClientContext c3;
  auto s3 = stub_->ControllerSession(&c3);
  ASSERT_TRUE(s3->Write(Register("r1", 1000)));
  ASSERT_TRUE(s3->Read(&in));
  EXPECT_TRUE(in.has_accepted());
  c3.TryCancel();
  s3->Finish();
}

TEST_F(GatewayService, FirstMessageMustRegister) {
  grpc::ClientContext c;
  auto s = stub_->ControllerSession(&c);
  v1::ControllerSessionRequest hb;
  hb.mutable_heartbeat();
  ASSERT_TRUE(s->Write(hb));
  v1::ControllerSessionResponse in;
  EXPECT_FALSE(s->Read(&in));
  EXPECT_EQ(s->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(GatewayService, ASilentControllerIsMarkedLostAndItsStreamEnds) {
  grpc::ClientContext c;
  auto s = stub_->ControllerSession(&c);
  ASSERT_TRUE(s->Write(Register("quiet", 50)));
  v1::ControllerSessionResponse in;
  ASSERT_TRUE(s->Read(&in));
  ASSERT_TRUE(in.has_accepted());
  EXPECT_EQ(in.accepted().lost_after_ms(), 150);
  int heartbeats = 0;
  while (s->Read(&in)) heartbeats += in.has_heartbeat();
  const grpc::Status st = s->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(st.error_message(), HasSubstr("session marked lost: no message for"));
  EXPECT_GE(heartbeats, 1) << "the gateway heartbeats too";
  EXPECT_FALSE(Connected("quiet"));
}

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(GatewayService, EStopLatchesUntilReset) {
  FakeRobot robot;
  robot.execute_ms = 60000;  // the first skill runs until stopped
  Controller controller(host_->address(), &robot);
  ASSERT_TRUE(WaitFor([&] { return Connected("r1"); }));

  grpc::Status run_status;
  v1::EpisodeReport report;
  std::thread runner([&] { report = Run(v1::EPISODE_MODE_AUTONOMOUS, &run_status); });
  if (!WaitFor([&] { return robot.executed() == 1; })) {
    runner.join();
    controller.Stop();
    FAIL() << "the first command never reached the robot; episode: " << run_status.error_message() << " "
           << report.ShortDebugString();
  }
  {
    v1::EStopRequest req;
    req.set_robot_id("r1");
    req.set_reason("operator pressed stop");
    v1::EStopResponse resp;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2000);
    ASSERT_TRUE(stub_->EStop(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.canceled(), 1);
  }
  runner.join();
  ASSERT_TRUE(run_status.ok()) << run_status.error_message();
  EXPECT_THAT(report.end_reason(), HasSubstr("e-stop: operator pressed stop"));
  ASSERT_EQ(report.steps_size(), 1);
  EXPECT_EQ(report.steps(0).command_state(), v1::COMMAND_STATE_CANCELED);
  ASSERT_TRUE(WaitFor([&] { return !robot.estops().empty(); })) << "EStopCommand reached the controller";
  EXPECT_EQ(robot.estops()[0], "operator pressed stop");
  {
    v1::GetResultRequest gr;
    gr.set_command_id(report.steps(0).command_id());
    for (int i = 0; i < 2; ++i) {
      v1::GetResultResponse got;
      grpc::ClientContext ctx;
      SetDeadline(&ctx, 2000);
      ASSERT_TRUE(stub_->GetResult(&ctx, gr, &got).ok());
      const v1::CommandResult& res = got.result();
      EXPECT_EQ(res.state(), v1::COMMAND_STATE_CANCELED);
      EXPECT_THAT(res.reason(), HasSubstr("e-stop"));
    }
  }

  // Latched: episodes are refused and nothing reaches the robot.
  robot.execute_ms = 10;
  for (int i = 0; i < 2; ++i) {
    Run(v1::EPISODE_MODE_AUTONOMOUS, &run_status);
    EXPECT_EQ(run_status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(run_status.error_message(), HasSubstr("latched"));
  }
  {
    // The refusals leave nothing behind: no episode, nothing in flight, still latched.
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2000);
    v1::ListRobotsResponse r;
    ASSERT_TRUE(stub_->ListRobots(&ctx, {}, &r).ok());
    ASSERT_EQ(r.robots_size(), 1);
    EXPECT_TRUE(r.robots(0).estopped());
    EXPECT_TRUE(r.robots(0).episode_id().empty());
    EXPECT_TRUE(r.robots(0).command_id().empty());
  }
  EXPECT_EQ(robot.executed(), 1);

  {
    v1::ResetEStopRequest req;
    req.set_robot_id("r1");
    req.set_operator_id("alice");
    v1::ResetEStopResponse resp;
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2000);
    ASSERT_TRUE(stub_->ResetEStop(&ctx, req, &resp).ok());
  }
  report = Run(v1::EPISODE_MODE_AUTONOMOUS, &run_status);
  ASSERT_TRUE(run_status.ok()) << run_status.error_message();
  EXPECT_TRUE(report.completed()) << report.end_reason();
  EXPECT_EQ(report.steps_size(), 3);
  EXPECT_EQ(robot.executed(), 4);

  controller.Stop();
}

TEST_F(GatewayService, WatchEpisodeStreamsTheEpisode) {
  FakeRobot robot;
  Controller controller(host_->address(), &robot);
  ASSERT_TRUE(WaitFor([&] { return Connected("r1"); }));
  grpc::Status st;
  const v1::EpisodeReport report = Run(v1::EPISODE_MODE_EVALUATION, &st);
  ASSERT_TRUE(st.ok()) << st.error_message();
  v1::WatchEpisodeRequest wr;
  wr.set_episode_id(report.episode_id());
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 5000);
  auto reader = stub_->WatchEpisode(&ctx, wr);
  v1::WatchEpisodeResponse item;
  std::vector<v1::EpisodeEventKind> kinds;
  int64_t last_seq = 0;
  while (reader->Read(&item)) {
    const v1::EpisodeEvent& ev = item.event();
    kinds.push_back(ev.kind());
    EXPECT_GT(ev.event_sequence(), last_seq);
    last_seq = ev.event_sequence();
  }
  EXPECT_TRUE(reader->Finish().ok());
  ASSERT_FALSE(kinds.empty());
  EXPECT_EQ(kinds.front(), v1::EPISODE_EVENT_STARTED);
  EXPECT_EQ(kinds.back(), v1::EPISODE_EVENT_ENDED);
  {
    v1::GetRunReportRequest gr;
    gr.set_episode_id(report.episode_id());
    v1::GetRunReportResponse again;
    grpc::ClientContext c2;
    SetDeadline(&c2, 2000);
    ASSERT_TRUE(stub_->GetRunReport(&c2, gr, &again).ok());
    EXPECT_EQ(again.report().SerializeAsString(), report.SerializeAsString());
  }
  controller.Stop();
}

}  // namespace
}  // namespace concepttree::services
