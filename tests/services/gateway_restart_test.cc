// The gateway binary killed with SIGKILL (no shutdown, no flush) and started again on the same
// data: a latched e-stop is still latched and listed, a reset must name its operator, and a
// recorded reset survives the next kill too. What the issue measured failing ("a kill -9 and
// restart of the gateway cleared it").
#include <string>

#include "concepttree/v1/gateway.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "tests/services/local_stack.h"

namespace concepttree {
namespace {

using ::testing::HasSubstr;

grpc::Status Call(const std::string& addr, const std::function<grpc::Status(v1::GatewayService::Stub&,
                                                                                grpc::ClientContext*)>& rpc) {
  auto stub = v1::GatewayService::NewStub(services::MakeChannel(addr));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 5000);
  return rpc(*stub, &ctx);
}

// The robot's row in ListRobots; robot_id empty when the gateway does not list it.
v1::RobotInfo Robot(const std::string& addr, const std::string& robot) {
  v1::ListRobotsResponse resp;
  const grpc::Status s = Call(addr, [&](v1::GatewayService::Stub& stub, grpc::ClientContext* c) {
    return stub.ListRobots(c, v1::ListRobotsRequest(), &resp);
  });
  EXPECT_TRUE(s.ok()) << s.error_message();
  for (const auto& r : resp.robots())
    if (r.robot_id() == robot) return r;
  return {};
}

TEST(GatewayProcess, TheEStopSurvivesKill9) {
  auto stack = testing::LocalStack::Start({"gateway"});
  ASSERT_TRUE(stack.ok()) << stack.status();
  testing::LocalStack& s = **stack;
  v1::EStopRequest stop;
  stop.set_robot_id("panda-1");
  stop.set_reason("hand in the workspace");
  v1::EStopResponse stopped;
  ASSERT_TRUE(Call(s.Address("gateway"), [&](v1::GatewayService::Stub& stub, grpc::ClientContext* c) {
                return stub.EStop(c, stop, &stopped);
              }).ok());

  s.Kill("gateway");
  ASSERT_TRUE(s.Restart("gateway").ok());
  v1::RobotInfo r = Robot(s.Address("gateway"), "panda-1");
  EXPECT_EQ(r.robot_id(), "panda-1") << "the restored latch is listed before the robot reconnects";
  EXPECT_TRUE(r.estopped());
  EXPECT_EQ(r.estop_reason(), "hand in the workspace");

  v1::ResetEStopRequest reset;
  reset.set_robot_id("panda-1");
  v1::ResetEStopResponse done;
  const grpc::Status anonymous = Call(s.Address("gateway"), [&](v1::GatewayService::Stub& stub, grpc::ClientContext* c) {
    return stub.ResetEStop(c, reset, &done);
  });
  EXPECT_EQ(anonymous.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(anonymous.error_message(), HasSubstr("operator_id is required"));
  reset.set_operator_id("alice");
  reset.set_reason("workspace clear");
  ASSERT_TRUE(Call(s.Address("gateway"), [&](v1::GatewayService::Stub& stub, grpc::ClientContext* c) {
                return stub.ResetEStop(c, reset, &done);
              }).ok());

  s.Kill("gateway");
  ASSERT_TRUE(s.Restart("gateway").ok());
  EXPECT_FALSE(Robot(s.Address("gateway"), "panda-1").estopped()) << "the recorded reset survives too";
}

}  // namespace
}  // namespace concepttree
