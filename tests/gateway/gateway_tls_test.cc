// The closed loop with mutual TLS (issue 10): every service, the simulated controller (its
// robot's certificate for the gateway and ingest, the labeler's for the store) and this
// test's operator authenticate with scripts/make_certs.sh's certificates, and the roles hold
// on the real stack: a viewer watches but does not act, a controller speaks only for its own
// robot, an operator acts only under its own name; a refused call changes nothing.
#include "concepttree/v1/ingest.grpc.pb.h"
#include "services/common/security.h"
#include "tests/gateway/closed_loop_fixture.h"

namespace concepttree::closed_loop_test {
namespace {

class ClosedLoopOverTls : public ClosedLoop {
 protected:
  static void SetUpTestSuite() {
    certs_ = new std::string(testing::MakeTestCertificates(
        std::string("store:service ingest:service concept:service policy:service gateway:service "
                    "labeler:service operator:operator viewer:viewer ") +
        kRobot + ":controller"));
    ASSERT_FALSE(certs_->empty()) << "scripts/make_certs.sh failed";
    SetUpStack(*certs_);
  }
  static void TearDownTestSuite() {
    ClosedLoop::TearDownTestSuite();
    if (certs_ && !certs_->empty()) std::filesystem::remove_all(*certs_);
    delete certs_;
    certs_ = nullptr;
  }
  static services::Security As(const std::string& identity) {
    auto s = services::LoadTlsDir(*certs_, identity);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : services::Security{};
  }
  static std::unique_ptr<v1::GatewayService::Stub> GatewayAs(const std::string& identity) {
    return v1::GatewayService::NewStub(MakeChannel(stack_->Address("gateway"), As(identity)));
  }
  static int StoredEpisodes() {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ListEpisodesResponse r;
    EXPECT_TRUE(store_->ListEpisodes(&ctx, {}, &r).ok());
    return r.episodes_size();
  }
  static v1::RobotInfo Robot(const std::string& id) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ListRobotsResponse r;
    EXPECT_TRUE(gateway_->ListRobots(&ctx, {}, &r).ok());
    for (const auto& info : r.robots())
      if (info.robot_id() == id) return info;
    return {};
  }
  inline static std::string* certs_ = nullptr;
};

TEST_F(ClosedLoopOverTls, AnEvaluationEpisodeRunsWithEveryPeerAuthenticated) {
  const auto& expert = sim::GetTask(kTask).expert_sequence;
  const v1::EpisodeReport rep = Run(Request(v1::EPISODE_MODE_EVALUATION));
  ASSERT_EQ(rep.steps_size(), static_cast<int>(expert.size())) << rep.end_reason();
  EXPECT_TRUE(rep.completed()) << rep.end_reason();
  ExpectRecordsMatch(rep);
  // Each service says at start that it serves TLS.
  for (const char* name : {"store", "ingest", "concept", "policy", "gateway"}) {
    auto log = util::ReadFile(stack_->data_dir() + "/" + name + ".log");
    ASSERT_TRUE(log.ok()) << log.status();
    EXPECT_THAT(*log, HasSubstr("\"event\":\"listening\"")) << name;
    EXPECT_THAT(*log, HasSubstr("\"tls\":true")) << name;
  }
}

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(ClosedLoopOverTls, RolesHoldOnTheRealStackAndARefusalChangesNothing) {
  const int episodes = StoredEpisodes();
  // A viewer lists robots but neither runs an episode nor stops the arm.
  auto viewer = GatewayAs("viewer");
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ListRobotsResponse r;
    EXPECT_TRUE(viewer->ListRobots(&ctx, {}, &r).ok());
  }
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::RunEpisodeResponse rep;
    const grpc::Status s = viewer->RunEpisode(&ctx, Request(v1::EPISODE_MODE_AUTONOMOUS), &rep);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  }
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::EStopRequest req;
    req.set_robot_id(kRobot);
    v1::EStopResponse out;
    EXPECT_EQ(viewer->EStop(&ctx, req, &out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  }
  EXPECT_FALSE(Robot(kRobot).estopped());
  // The robot's own certificate does not run episodes either.
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::RunEpisodeResponse rep;
    EXPECT_EQ(GatewayAs(kRobot)->RunEpisode(&ctx, Request(v1::EPISODE_MODE_AUTONOMOUS), &rep).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  EXPECT_EQ(StoredEpisodes(), episodes) << "a refused RunEpisode created an episode";

  // A controller registers only as the robot its certificate names.
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    auto stream = GatewayAs(kRobot)->ControllerSession(&ctx);
    v1::ControllerSessionRequest m;
    m.mutable_register_()->set_robot_id("panda-impostor");
    ASSERT_TRUE(stream->Write(m));
    v1::ControllerSessionResponse reply;
    EXPECT_FALSE(stream->Read(&reply));
    const grpc::Status s = stream->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("only speak for its own robot"));
  }
  EXPECT_TRUE(Robot("panda-impostor").robot_id().empty());
  // ... and streams only its own robot's camera.
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::StreamFramesResponse stats;
    auto ingest = v1::IngestService::NewStub(MakeChannel(stack_->Address("ingest"), As(kRobot)));
    auto writer = ingest->StreamFrames(&ctx, &stats);
    v1::StreamFramesRequest item;
    v1::Frame& f = *item.mutable_frame();
    f.set_robot_id("panda-impostor");
    f.set_camera_id("side");
    f.set_sequence(1);
    writer->Write(item);
    writer->WritesDone();
    const grpc::Status s = writer->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  }
  // An operator resets an e-stop only under its own name.
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::ResetEStopRequest req;
    req.set_robot_id(kRobot);
    req.set_operator_id("someone-else");
    req.set_reason("test");
    v1::ResetEStopResponse out;
    const grpc::Status s = gateway_->ResetEStop(&ctx, req, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("the certificate names operator"));
  }
  // Every refusal above is a security event in the service's log.
  for (const char* name : {"gateway", "ingest"}) {
    auto log = util::ReadFile(stack_->data_dir() + "/" + name + ".log");
    ASSERT_TRUE(log.ok()) << log.status();
    EXPECT_THAT(*log, HasSubstr("\"event\":\"security_denied\"")) << name;
  }
}

}  // namespace
}  // namespace concepttree::closed_loop_test
