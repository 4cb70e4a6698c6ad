// ctree episode run | report, ctree robots, ctree estop [--reset]: the gateway's client.
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::MakeChannel;
using services::UnaryCall;

absl::StatusOr<v1::EpisodeMode> ParseMode(const std::string& m) {
  if (m == "autonomous") return v1::EPISODE_MODE_AUTONOMOUS;
  if (m == "evaluation") return v1::EPISODE_MODE_EVALUATION;
  if (m == "supervised") return v1::EPISODE_MODE_SUPERVISED;
  if (m == "record") return v1::EPISODE_MODE_RECORD;
  return absl::InvalidArgumentError(absl::StrCat("unknown --mode '", m, "' (autonomous, evaluation, supervised, record)"));
}

std::string StateName(v1::CommandState s) {
  std::string n = v1::CommandState_Name(s);
  const std::string prefix = "COMMAND_STATE_";
  return n.rfind(prefix, 0) == 0 ? n.substr(prefix.size()) : n;
}

void PrintReport(const v1::EpisodeReport& r) {
  std::printf("episode %s  task %s  mode %s\n", r.episode_id().c_str(), r.task().c_str(),
              v1::EpisodeMode_Name(r.mode()).c_str());
  std::printf("%-4s %-30s %-30s %-30s %-10s %s\n", "step", "predicted", "expected", "executed", "command", "decision");
  for (const auto& s : r.steps())
    std::printf("%-4d %-30s %-30s %-30s %-10s %s%s%s\n", s.step(), s.predicted_skill().c_str(),
                s.expected_skill().c_str(), s.executed_skill().c_str(), StateName(s.command_state()).c_str(),
                s.decision_id().c_str(), s.overridden() ? "  [override]" : "",
                s.reason().empty() ? "" : ("  " + s.reason()).c_str());
  std::printf("completed: %s   completion rate: %.3f   end: %s\n", r.completed() ? "yes" : "no", r.completion_rate(),
              r.end_reason().c_str());
}

absl::Status Run(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  v1::RunEpisodeRequest req;
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  req.set_task(task);
  req.set_robot_id(a.Get("robot", "panda-sim"));
  ASSIGN_OR_RETURN(v1::EpisodeMode mode, ParseMode(a.Get("mode", "evaluation")));
  req.set_mode(mode);
  req.set_episode_id(a.Get("episode-id", ""));
  req.set_split(a.Get("split", ""));
  ASSIGN_OR_RETURN(int max_steps, a.Int("max-steps", 0));
  req.set_max_steps(max_steps);
  ASSIGN_OR_RETURN(int timeout_s, a.Int("timeout", 600));
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::EpisodeReport r,
                   UnaryCall<v1::EpisodeReport>("gateway.RunEpisode", timeout_s * 1000,
                                                [&](grpc::ClientContext* c, v1::EpisodeReport* o) {
                                                  return stub->RunEpisode(c, req, o);
                                                }));
  PrintReport(r);
  return absl::OkStatus();
}

absl::Status Report(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (a.positional().size() != 1) return absl::InvalidArgumentError("give one episode id: ctree episode report ID");
  v1::GetEpisodeReportRequest req;
  req.set_episode_id(a.positional()[0]);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::EpisodeReport r, UnaryCall<v1::EpisodeReport>("gateway.GetEpisodeReport", ClientDeadline(a),
                                                                     [&](grpc::ClientContext* c, v1::EpisodeReport* o) {
                                                                       return stub->GetEpisodeReport(c, req, o);
                                                                     }));
  PrintReport(r);
  return absl::OkStatus();
}

absl::Status Robots(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  v1::ListRobotsRequest req;
  ASSIGN_OR_RETURN(v1::ListRobotsResponse r, UnaryCall<v1::ListRobotsResponse>("gateway.ListRobots", ClientDeadline(a),
                                                                              [&](grpc::ClientContext* c, v1::ListRobotsResponse* o) {
                                                                                return stub->ListRobots(c, req, o);
                                                                              }));
  std::printf("%-14s %-10s %-9s %-9s %s\n", "robot", "connected", "estopped", "obs pose", "skills");
  for (const auto& rb : r.robots())
    std::printf("%-14s %-10s %-9s %-9s %d\n", rb.robot_id().c_str(), rb.connected() ? "yes" : "no",
                rb.estopped() ? "LATCHED" : "no", rb.at_observation_pose() ? "yes" : "no", rb.skills_size());
  return absl::OkStatus();
}

absl::Status EStop(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const std::string robot = a.Get("robot", "");
  const bool reset = a.Bool("reset");
  const std::string reason = a.Get("reason", "operator e-stop from ctree");
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  if (reset) {
    v1::ResetEStopRequest req;
    req.set_robot_id(robot);
    req.set_operator_id("ctree");
    RETURN_IF_ERROR(UnaryCall<v1::ResetEStopResponse>("gateway.ResetEStop", ClientDeadline(a),
                                                      [&](grpc::ClientContext* c, v1::ResetEStopResponse* o) {
                                                        return stub->ResetEStop(c, req, o);
                                                      })
                        .status());
    std::printf("e-stop reset%s\n", robot.empty() ? " for every robot" : (" for " + robot).c_str());
    return absl::OkStatus();
  }
  v1::EStopRequest req;
  req.set_robot_id(robot);
  req.set_reason(reason);
  ASSIGN_OR_RETURN(v1::EStopResponse r, UnaryCall<v1::EStopResponse>("gateway.EStop", 5000,
                                                                    [&](grpc::ClientContext* c, v1::EStopResponse* o) {
                                                                      return stub->EStop(c, req, o);
                                                                    }));
  std::printf("E-STOP latched%s; %d command(s) canceled. Clear with: ctree estop --reset\n",
              robot.empty() ? " on every robot" : (" on " + robot).c_str(), r.canceled());
  return absl::OkStatus();
}

const char kAddr[] = "  Gateway address: --gateway ADDR or --data DIR (stack.json); default 127.0.0.1:50056.\n";

std::vector<Command> GatewayCommands() {
  return {
      {"episode", "run", "run an episode on a robot through the gateway",
       std::string("usage: ctree episode run --task T [--robot panda-sim] [--mode evaluation|autonomous|supervised|record]\n"
                   "                         [--episode-id ID] [--split train] [--max-steps N] [--timeout 600]\n"
                   "  --split   the stored episode's split (record mode: 'train' makes it training data)\n") + kAddr,
       {}, Run},
      {"episode", "report", "the report of a running or finished episode",
       std::string("usage: ctree episode report EPISODE_ID\n") + kAddr, {}, Report},
      {"robots", "", "robots connected to the gateway", std::string("usage: ctree robots\n") + kAddr, {}, Robots},
      {"estop", "", "emergency stop (latches until --reset)",
       std::string("usage: ctree estop [--robot R] [--reason TEXT] | ctree estop --reset [--robot R]\n") + kAddr,
       {"reset"}, EStop},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(GatewayCommands);

}  // namespace concepttree::cli
