// gateway_service: the robot gateway (controller sessions, commands, episodes, e-stop).
#include <chrono>
#include <csignal>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "services/common/config.h"
#include "services/common/log_fields.h"
#include "services/common/security_flags.h"
#include "services/gateway/gateway_service.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default 127.0.0.1:50056)");
ABSL_FLAG(std::string, store, "", "store service address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, ingest, "", "ingest service address (default 127.0.0.1:50051)");
ABSL_FLAG(std::string, policy, "", "policy service address (default 127.0.0.1:50053)");
ABSL_FLAG(std::string, concept_service, "", "accepted for a uniform stack command line; the gateway reaches "
                                            "concepts through the policy service");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file");
ABSL_FLAG(int, deadline_ms, 0, "deadline of outgoing calls (default 10000)");
ABSL_FLAG(int, heartbeat_ms, 1000, "heartbeat interval sent to and expected from controllers");
ABSL_FLAG(int, lost_after_heartbeats, 3, "a controller silent for this many of its heartbeat intervals is lost");
ABSL_FLAG(int, min_lost_after_ms, 2000, "... but never sooner than this");
ABSL_FLAG(int, estop_ack_timeout_ms, 2000,
          "a connected controller that does not acknowledge an e-stop within this loses its session");
ABSL_FLAG(int, max_frame_age_ms, 2000, "default: decision frames older than this are not used");
ABSL_FLAG(int, command_timeout_ms, 30000, "default per-command deadline");
ABSL_FLAG(int, approval_timeout_ms, 60000, "default wait for an operator's approval (supervised mode)");
ABSL_FLAG(int, observation_timeout_ms, 15000, "wait for the arm at the observation pose / EpisodeReady");
ABSL_FLAG(int, frame_wait_ms, 5000, "wait for a camera frame newer than the last command's end");
ABSL_FLAG(std::string, estop_state, "gateway_estop.json",
          "file that keeps the e-stop latch across restarts (written durably on every change; unreadable at "
          "start = every robot latched); empty = in memory only");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  absl::SetProgramUsageMessage(
      "gateway_service --listen 127.0.0.1:50056 --store 127.0.0.1:50054 --ingest 127.0.0.1:50051 "
      "--policy 127.0.0.1:50053");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto cfg = cs::LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) {
    std::fprintf(stderr, "gateway_service: %s\n", std::string(cfg.status().message()).c_str());
    return 2;
  }
  cs::ServerOptions opt = cs::ServerOptionsFrom(*cfg, "gateway", cs::kDefaultGateway);
  if (!absl::GetFlag(FLAGS_listen).empty()) opt.listen_address = absl::GetFlag(FLAGS_listen);
  const std::vector<std::string> peer_addresses = {
      cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore),
      cs::PeerAddress(absl::GetFlag(FLAGS_ingest), cfg->peers().ingest(), cs::kDefaultIngest),
      cs::PeerAddress(absl::GetFlag(FLAGS_policy), cfg->peers().policy(), cs::kDefaultPolicy),
  };
  if (auto s = cs::ApplyServiceSecurity(*cfg, peer_addresses, &opt); !s.ok()) {
    std::fprintf(stderr, "gateway_service: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  opt.health_names = {"concepttree.v1.GatewayService"};
  // Controllers heartbeat every second or faster; let their pings through.
  opt.keepalive_time_ms = std::min(opt.keepalive_time_ms, 10000);
  const int dl = absl::GetFlag(FLAGS_deadline_ms) > 0 ? absl::GetFlag(FLAGS_deadline_ms) : cs::ClientDeadlineMs(*cfg);
  const auto& peers = cfg->peers();
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_store), peers.store(), cs::kDefaultStore)));
  std::shared_ptr<v1::IngestService::StubInterface> ingest = v1::IngestService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_ingest), peers.ingest(), cs::kDefaultIngest)));
  std::shared_ptr<v1::PolicyService::StubInterface> policy = v1::PolicyService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_policy), peers.policy(), cs::kDefaultPolicy)));

  cs::GatewayOptions go;
  go.heartbeat_ms = std::max(10, absl::GetFlag(FLAGS_heartbeat_ms));
  go.lost_after_heartbeats = std::max(1, absl::GetFlag(FLAGS_lost_after_heartbeats));
  go.min_lost_after_ms = std::max(0, absl::GetFlag(FLAGS_min_lost_after_ms));
  go.estop_ack_timeout_ms = std::max(10, absl::GetFlag(FLAGS_estop_ack_timeout_ms));
  go.default_max_frame_age_ms = absl::GetFlag(FLAGS_max_frame_age_ms);
  go.default_command_timeout_ms = absl::GetFlag(FLAGS_command_timeout_ms);
  go.default_approval_timeout_ms = absl::GetFlag(FLAGS_approval_timeout_ms);
  go.observation_timeout_ms = absl::GetFlag(FLAGS_observation_timeout_ms);
  go.frame_wait_ms = absl::GetFlag(FLAGS_frame_wait_ms);
  go.estop_state_path = absl::GetFlag(FLAGS_estop_state);
  go.log = [](const std::string& fields) { cs::LogLine("gateway", fields); };
  cs::GatewayCore core(go, cs::MakeGrpcGatewayPeers(store, ingest, policy, dl));
  // Commands an earlier gateway process left unended are recorded ABORTED before any
  // controller can connect; none is resent. The store may still be starting: a few tries.
  for (int attempt = 1;; ++attempt) {
    auto reconciled = core.ReconcileUnresolvedCommands();
    if (reconciled.ok()) {
      cs::LogLine("gateway", cs::LogFields({{"event", "commands_reconciled"}, {"count", *reconciled}}));
      break;
    }
    if (attempt == 10) {
      cs::LogLine("gateway", cs::LogFields({{"event", "reconcile_failed"},
                                            {"error", std::string(reconciled.status().message())}}));
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  cs::GatewayServiceImpl impl(&core);
  auto host = cs::ServiceHost::BuildAndStart(opt, {&impl});
  if (!host.ok()) {
    std::fprintf(stderr, "gateway_service: %s\n", std::string(host.status().message()).c_str());
    return 1;
  }
  // Like ServiceHost::RunUntilSignal, but episodes end and controllers are told first, so
  // the server's grace period is not spent waiting for long RunEpisode calls.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  int sig = 0;
  sigwait(&set, &sig);
  cs::LogLine("gateway", "\"event\":\"signal\",\"signal\":" + std::to_string(sig));
  core.Shutdown();
  (*host)->Shutdown();
  return 0;
}
