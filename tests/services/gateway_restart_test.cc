// The gateway binary killed with SIGKILL (no shutdown, no flush) and started again on the same
// data: a latched e-stop is still latched and listed, a reset must name its operator, and a
// recorded reset survives the next kill too. What the issue measured failing ("a kill -9 and
// restart of the gateway cleared it"). And the commands a killed gateway left open are
// reconciled by the next one.
#include <string>

#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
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


// What a gateway killed mid-episode leaves in the store: a command recorded PENDING before it
// was sent and one the controller was executing. The restarted gateway records both ABORTED
// with the reason before any controller can connect, resends neither, and leaves an ended
// command alone.
TEST(GatewayProcess, ARestartedGatewayReconcilesTheCommandsItsPredecessorLeftOpen) {
  auto stack = testing::LocalStack::Start({"store", "gateway"});
  ASSERT_TRUE(stack.ok()) << stack.status();
  testing::LocalStack& s = **stack;
  auto store = v1::StoreService::NewStub(services::MakeChannel(s.Address("store")));
  auto unary = [](const std::function<grpc::Status(grpc::ClientContext*)>& rpc) {
    grpc::ClientContext ctx;
    services::SetDeadline(&ctx, 5000);
    return rpc(&ctx);
  };
  v1::CreateEpisodeRequest ep;
  ep.mutable_episode()->set_episode_id("ep-killed");
  ep.mutable_episode()->set_task("heat-bread");
  v1::CreateEpisodeResponse ep_out;
  ASSERT_TRUE(unary([&](grpc::ClientContext* c) { return store->CreateEpisode(c, ep, &ep_out); }).ok());
  const std::pair<const char*, v1::CommandState> rows[] = {{"c-done", v1::COMMAND_STATE_SUCCEEDED},
                                                           {"c-executing", v1::COMMAND_STATE_EXECUTING},
                                                           {"c-pending", v1::COMMAND_STATE_PENDING}};
  for (int i = 0; i < 3; ++i) {
    v1::PutCommandRequest put;
    v1::CommandResult& c = *put.mutable_command();
    c.set_command_id(rows[i].first);
    c.set_episode_id("ep-killed");
    c.set_robot_id("panda-1");
    c.set_step(i);
    c.set_sequence(i + 1);
    c.set_skill("open(microwave)");
    c.set_state(rows[i].second);
    v1::PutCommandResponse out;
    ASSERT_TRUE(unary([&](grpc::ClientContext* ctx) { return store->PutCommand(ctx, put, &out); }).ok());
  }

  s.Kill("gateway");
  ASSERT_TRUE(s.Restart("gateway").ok());

  v1::ListCommandsRequest all;
  all.set_episode_id("ep-killed");
  v1::ListCommandsResponse listed;
  ASSERT_TRUE(unary([&](grpc::ClientContext* c) { return store->ListCommands(c, all, &listed); }).ok());
  ASSERT_EQ(listed.commands_size(), 3);
  EXPECT_EQ(listed.commands(0).state(), v1::COMMAND_STATE_SUCCEEDED) << "an ended command never changes";
  for (int i = 1; i < 3; ++i) {
    EXPECT_EQ(listed.commands(i).state(), v1::COMMAND_STATE_ABORTED) << listed.commands(i).command_id();
    EXPECT_THAT(listed.commands(i).reason(), HasSubstr("the gateway restarted before this command's end was stored"));
    EXPECT_THAT(listed.commands(i).reason(), HasSubstr("it is not resent"));
    EXPECT_TRUE(listed.commands(i).has_ended());
  }
  EXPECT_THAT(listed.commands(1).reason(), HasSubstr("COMMAND_STATE_EXECUTING"));
  v1::ListCommandsRequest open;
  open.set_unresolved_only(true);
  ASSERT_TRUE(unary([&](grpc::ClientContext* c) { return store->ListCommands(c, open, &listed); }).ok());
  EXPECT_EQ(listed.commands_size(), 0) << "nothing is left open";
  EXPECT_THAT(s.Log("gateway"), HasSubstr("\"count\":2,\"event\":\"commands_reconciled\""));
  // Neither id nor unresolved_only: a clear refusal.
  const grpc::Status bad =
      unary([&](grpc::ClientContext* c) { return store->ListCommands(c, v1::ListCommandsRequest(), &listed); });
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad.error_message(), HasSubstr("unresolved_only"));
}

}  // namespace
}  // namespace concepttree
