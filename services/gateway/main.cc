// gateway_service: the robot gateway (controller sessions, commands, episodes, e-stop).
#include <algorithm>
#include <chrono>
#include <thread>

#include "absl/flags/flag.h"
#include "services/common/log_fields.h"
#include "services/common/service_main.h"
#include "services/gateway/gateway_service.h"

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
ABSL_FLAG(int, store_pause_ms, 10000,
          "an episode whose command record the store refused pauses this long for the store to come back "
          "(0..600000; 0: it ends at once)");
ABSL_FLAG(int, stored_frame_wait_ms, 0,
          "wait up to this long for the decision frame to be stored before deciding (0: decide at once; the store "
          "links the decision to its frame when ingest stores it)");
ABSL_FLAG(std::string, estop_state, "gateway_estop.json",
          "file that keeps the e-stop latch across restarts (written durably on every change; unreadable at "
          "start = every robot latched); empty = in memory only");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "gateway", "[--estop_state FILE] [--heartbeat_ms MS] ...");
  // Controllers heartbeat every second or faster; let their pings through.
  m.server().keepalive_time_ms = std::min(m.server().keepalive_time_ms, 10000);
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  std::shared_ptr<v1::IngestService::StubInterface> ingest = v1::IngestService::NewStub(m.Channel("ingest"));
  std::shared_ptr<v1::PolicyService::StubInterface> policy = v1::PolicyService::NewStub(m.Channel("policy"));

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
  go.stored_frame_wait_ms = std::clamp(absl::GetFlag(FLAGS_stored_frame_wait_ms), 0, go.frame_wait_ms);
  go.store_pause_ms = std::clamp(absl::GetFlag(FLAGS_store_pause_ms), 0, 600000);
  go.estop_state_path = absl::GetFlag(FLAGS_estop_state);
  go.log = [](const std::string& fields) { cs::LogLine("gateway", fields); };
  cs::GatewayCore core(go, cs::MakeGrpcGatewayPeers(store, ingest, policy, m.deadline_ms()));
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
  // Episodes end and controllers are told before the server drains, so the grace period is
  // not spent waiting for long RunEpisode calls.
  return m.Serve({&impl}, [&core] { core.Shutdown(); });
}
