// ctree episode run | report, ctree robots, ctree estop [--reset]: the gateway's client.
#include <cstdio>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::MakeChannel;
using services::Call;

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
                s.decision_id().c_str(), s.overridden() ? "  [override]" : (s.gated() ? "  [gated]" : ""),
                s.reason().empty() ? "" : ("  " + s.reason()).c_str());
  if (r.mode() == v1::EPISODE_MODE_EVALUATION)
    std::printf("completed: %s   completion rate: %.3f   end: %s\n", r.completed() ? "yes" : "no", r.completion_rate(),
                r.end_reason().c_str());
  else
    std::printf("completed: %s   end: %s\n", r.completed() ? "yes" : "no", r.end_reason().c_str());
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
  ASSIGN_OR_RETURN(const double gate_margin, a.Double("gate-margin", 0));
  ASSIGN_OR_RETURN(const double gate_confidence, a.Double("gate-confidence", 0));
  if (gate_margin != 0 || gate_confidence != 0) {  // the gateway checks the ranges
    req.mutable_gate()->set_min_margin(gate_margin);
    req.mutable_gate()->set_min_confidence(gate_confidence);
  }
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::RunEpisodeResponse r,
                   Call("gateway.RunEpisode", timeout_s * 1000, *stub, &v1::GatewayService::StubInterface::RunEpisode, req));
  PrintReport(r.report());
  return absl::OkStatus();
}

absl::Status Report(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (a.positional().size() != 1) return absl::InvalidArgumentError("give one episode id: ctree episode report ID");
  v1::GetRunReportRequest req;
  req.set_episode_id(a.positional()[0]);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  auto live = Call("gateway.GetRunReport", dl, *stub, &v1::GatewayService::StubInterface::GetRunReport, req);
  if (live.ok()) {
    PrintReport(live->report());
    return absl::OkStatus();
  }
  // The gateway keeps recent episodes in memory only; ended ones are in the store.
  if (live.status().code() != absl::StatusCode::kNotFound && live.status().code() != absl::StatusCode::kUnavailable)
    return live.status();
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::GetEpisodeReportRequest stored_req;
  stored_req.set_episode_id(req.episode_id());
  auto stored =
      Call("store.GetEpisodeReport", dl, *store, &v1::StoreService::StubInterface::GetEpisodeReport, stored_req);
  if (!stored.ok())
    return absl::Status(stored.status().code(), absl::StrCat(live.status().message(), "; ", stored.status().message()));
  std::printf("(from the store: the gateway no longer holds this episode)\n");
  PrintReport(stored->report());
  return absl::OkStatus();
}

absl::Status Robots(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  v1::ListRobotsRequest req;
  ASSIGN_OR_RETURN(v1::ListRobotsResponse r, Call("gateway.ListRobots", dl, *stub, &v1::GatewayService::StubInterface::ListRobots, req));
  std::printf("%-14s %-10s %-9s %-9s %s\n", "robot", "connected", "estopped", "obs pose", "skills");
  for (const auto& rb : r.robots())
    std::printf("%-14s %-10s %-9s %-9s %d\n", rb.robot_id().c_str(), rb.connected() ? "yes" : "no",
                rb.estopped() ? "LATCHED" : "no", rb.at_observation_pose() ? "yes" : "no", rb.skills_size());
  return absl::OkStatus();
}

absl::Status EStop(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  const std::string robot = a.Get("robot", "");
  const bool reset = a.Bool("reset");
  const std::string reason = a.Get("reason", reset ? "" : "operator e-stop from ctree");
  // With TLS the gateway records the operator named by the certificate (a different
  // --operator is refused there); in plaintext the operator names itself ($USER by default).
  const char* user = std::getenv("USER");
  const std::string operator_id = a.Get("operator", !addr.tls_dir.empty() ? "" : user && *user ? user : "");
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  if (reset) {
    v1::ResetEStopRequest req;
    req.set_robot_id(robot);
    if (operator_id.empty() && addr.tls_dir.empty())
      return absl::InvalidArgumentError("an e-stop reset is recorded with who made it: pass --operator NAME");
    req.set_operator_id(operator_id);
    req.set_reason(reason);
    RETURN_IF_ERROR(Call("gateway.ResetEStop", dl, *stub, &v1::GatewayService::StubInterface::ResetEStop, req)
                        .status());
    std::printf("e-stop reset%s by %s\n",
                robot.empty() ? " (the global latch; robots latched on their own need --robot R)"
                              : (" for " + robot).c_str(),
                operator_id.empty() ? a.Get("identity", "operator").c_str() : operator_id.c_str());
    return absl::OkStatus();
  }
  v1::EStopRequest req;
  req.set_robot_id(robot);
  req.set_reason(reason);
  ASSIGN_OR_RETURN(v1::EStopResponse r, Call("gateway.EStop", 5000, *stub, &v1::GatewayService::StubInterface::EStop, req));
  std::printf("E-STOP latched%s; %d command(s) canceled. Clear with: ctree estop --reset\n",
              robot.empty() ? " on every robot" : (" on " + robot).c_str(), r.canceled());
  return absl::OkStatus();
}

// ---- operating a running episode (supervised mode, pause / step / resume, abort, watch)

absl::StatusOr<std::string> OneEpisodeId(Args& a, const char* usage) {
  if (a.positional().size() != 1) return absl::InvalidArgumentError(absl::StrCat("give one episode id: ", usage));
  return a.positional()[0];
}

void PrintOutcome(const v1::StepOutcome& s) {
  std::printf("step %d: predicted %s, executed %s -> %s%s%s\n", s.step(), s.predicted_skill().c_str(),
              s.executed_skill().empty() ? "(nothing)" : s.executed_skill().c_str(),
              StateName(s.command_state()).c_str(), s.overridden() ? " [override]" : "",
              s.reason().empty() ? "" : ("  " + s.reason()).c_str());
}

absl::Status Approve(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::ApproveRequest req;
  req.set_decision_id(a.Get("decision", ""));
  req.set_operator_id(a.Get("operator", addr.tls_dir.empty() ? "ctree" : ""));  // TLS: the certificate's name
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneEpisodeId(a, "ctree episode approve EPISODE_ID"));
  req.set_episode_id(id);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::ApproveResponse r, Call("gateway.Approve", dl, *stub, &v1::GatewayService::StubInterface::Approve, req));
  std::printf("approved decision %s: executing %s\n", r.decision_id().c_str(), r.skill().c_str());
  return absl::OkStatus();
}

absl::Status Override(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::OverrideRequest req;
  ASSIGN_OR_RETURN(std::string skill, a.Required("skill"));
  req.set_skill(skill);
  req.set_reason(a.Get("reason", ""));
  req.set_decision_id(a.Get("decision", ""));
  req.set_operator_id(a.Get("operator", addr.tls_dir.empty() ? "ctree" : ""));  // TLS: the certificate's name
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneEpisodeId(a, "ctree episode override EPISODE_ID --skill S"));
  req.set_episode_id(id);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::OverrideResponse r,
                   Call("gateway.Override", dl, *stub, &v1::GatewayService::StubInterface::Override, req));
  std::printf("override %s stored: executing %s\n", r.override_id().c_str(), skill.c_str());
  return absl::OkStatus();
}

absl::Status PauseResumeAbort(Args& a, const std::string& what) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  const std::string reason = a.Get("reason", "operator abort from ctree");
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneEpisodeId(a, ("ctree episode " + what + " EPISODE_ID").c_str()));
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  absl::Status s;
  if (what == "pause") {
    v1::PauseRequest req;
    req.set_episode_id(id);
    s = Call("gateway.Pause", dl, *stub, &v1::GatewayService::StubInterface::Pause, req).status();
  } else if (what == "resume") {
    v1::ResumeRequest req;
    req.set_episode_id(id);
    s = Call("gateway.Resume", dl, *stub, &v1::GatewayService::StubInterface::Resume, req)
            .status();
  } else {
    v1::AbortEpisodeRequest req;
    req.set_episode_id(id);
    req.set_reason(reason);
    s = Call("gateway.AbortEpisode", dl, *stub, &v1::GatewayService::StubInterface::AbortEpisode, req)
            .status();
  }
  RETURN_IF_ERROR(s);
  std::printf("episode %s: %s\n", id.c_str(), what == "pause" ? "paused (after the running command)"
                                              : what == "resume" ? "resumed" : "aborting");
  return absl::OkStatus();
}

absl::Status Pause(Args& a) { return PauseResumeAbort(a, "pause"); }
absl::Status Resume(Args& a) { return PauseResumeAbort(a, "resume"); }
absl::Status Abort(Args& a) { return PauseResumeAbort(a, "abort"); }

absl::Status StepOnce(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  ASSIGN_OR_RETURN(int timeout_s, a.Int("timeout", 300));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneEpisodeId(a, "ctree episode step EPISODE_ID"));
  v1::StepRequest req;
  req.set_episode_id(id);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  ASSIGN_OR_RETURN(v1::StepResponse r, Call("gateway.Step", timeout_s * 1000, *stub, &v1::GatewayService::StubInterface::Step, req));
  PrintOutcome(r.outcome());
  return absl::OkStatus();
}

absl::Status Watch(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  ASSIGN_OR_RETURN(int after, a.Int("after", 0));
  ASSIGN_OR_RETURN(int timeout_s, a.Int("timeout", 3600));
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (a.positional().size() > 1) return absl::InvalidArgumentError("give at most one episode id");
  v1::WatchEpisodeRequest req;
  if (!a.positional().empty()) req.set_episode_id(a.positional()[0]);
  req.set_after_sequence(after);
  auto stub = v1::GatewayService::NewStub(MakeChannel(addr.gateway));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, timeout_s * 1000);
  auto reader = stub->WatchEpisode(&ctx, req);
  return services::ReadStream<v1::WatchEpisodeResponse>("gateway.WatchEpisode", &ctx, reader.get(), [](const v1::WatchEpisodeResponse& item) {
    const v1::EpisodeEvent& e = item.event();
    std::printf("#%lld %s step %d %-17s %s%s%s\n", static_cast<long long>(e.event_sequence()), e.episode_id().c_str(),
                e.step(), EnumLabel(v1::EpisodeEventKind_Name(e.kind()), "EPISODE_EVENT_").c_str(), e.skill().c_str(), e.detail().empty() ? "" : "  ", e.detail().c_str());
    std::fflush(stdout);
    return true;
  });
}

// The commands the gateway stored for an episode: what the arm was told, and what happened.
absl::Status Commands(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneEpisodeId(a, "ctree episode commands EPISODE_ID"));
  v1::ListCommandsRequest req;
  req.set_episode_id(id);
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  ASSIGN_OR_RETURN(v1::ListCommandsResponse r,
                   Call("store.ListCommands", dl, *stub, &v1::StoreService::StubInterface::ListCommands, req));
  std::printf("%-4s %-4s %-30s %-10s %-38s %-38s %s\n", "step", "seq", "skill", "state", "command", "decision", "reason");
  for (const auto& c : r.commands())
    std::printf("%-4d %-4lld %-30s %-10s %-38s %-38s %s\n", c.step(), static_cast<long long>(c.sequence()),
                c.skill().c_str(), StateName(c.state()).c_str(), c.command_id().c_str(),
                c.decision_id().empty() ? "-" : c.decision_id().c_str(), c.reason().c_str());
  std::printf("%d command(s)\n", r.commands_size());
  return absl::OkStatus();
}

const char kAddr[] = "  Gateway address: --gateway ADDR or --data DIR (stack.json); default 127.0.0.1:50056.\n";

std::vector<Command> GatewayCommands() {
  return {
      {"episode", "run", "run an episode on a robot through the gateway",
       std::string("usage: ctree episode run --task T [--robot panda-sim] [--mode evaluation|autonomous|supervised|record]\n"
                   "                         [--episode-id ID] [--split train] [--max-steps N] [--timeout 600]\n"
                   "                         [--gate-margin M] [--gate-confidence C]\n"
                   "  --gate-margin M, --gate-confidence C  uncertainty gating (supervised / autonomous): a\n"
                   "            decision whose path margin is below M or path confidence below C waits for\n"
                   "            the operator (approve / override / step); the others run without waiting\n"
                   "  --split   the stored episode's split (record mode: 'train' makes it training data)\n") + kAddr,
       {}, Run},
      {"episode", "report", "the report of a running or finished episode",
       std::string("usage: ctree episode report EPISODE_ID\n") + kAddr, {}, Report},
      {"episode", "approve", "supervised mode: approve the pending decision",
       std::string("usage: ctree episode approve EPISODE_ID [--decision D] [--operator NAME]\n"
                   "  --decision  approve only if this is still the pending decision\n") + kAddr, {}, Approve},
      {"episode", "override", "supervised mode: execute another skill instead (stored as an override)",
       std::string("usage: ctree episode override EPISODE_ID --skill 'open(fridge)' [--reason TEXT] [--decision D]\n"
                   "                              [--operator NAME]\n") + kAddr, {}, Override},
      {"episode", "pause", "pause an episode after its running command",
       std::string("usage: ctree episode pause EPISODE_ID\n") + kAddr, {}, Pause},
      {"episode", "resume", "resume a paused episode", std::string("usage: ctree episode resume EPISODE_ID\n") + kAddr,
       {}, Resume},
      {"episode", "step", "run one step of a paused episode and print its outcome",
       std::string("usage: ctree episode step EPISODE_ID [--timeout 300]\n") + kAddr, {}, StepOnce},
      {"episode", "abort", "end a running episode (the running command is canceled)",
       std::string("usage: ctree episode abort EPISODE_ID [--reason TEXT]\n") + kAddr, {}, Abort},
      {"episode", "watch", "stream an episode's events (all episodes without an id)",
       std::string("usage: ctree episode watch [EPISODE_ID] [--after SEQUENCE] [--timeout 3600]\n") + kAddr, {}, Watch},
      {"episode", "commands", "the commands the store holds for an episode, with their outcomes",
       std::string("usage: ctree episode commands EPISODE_ID\n") + kAddr, {}, Commands},
      {"robots", "", "robots connected to the gateway", std::string("usage: ctree robots\n") + kAddr, {}, Robots},
      {"estop", "", "emergency stop (latches until --reset)",
       std::string("usage: ctree estop [--robot R] [--reason TEXT] | ctree estop --reset [--robot R] "
                   "[--operator NAME (default $USER)] [--reason TEXT]\n") +
           kAddr,
       {"reset"}, EStop},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(GatewayCommands);

}  // namespace concepttree::cli
