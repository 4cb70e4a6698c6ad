// Shared bootstrap of every ConceptTree service: the gRPC server with health checking,
// reflection, explicit message-size limits, keepalive, one structured log line per
// request, and graceful shutdown on SIGTERM / SIGINT.
//
//   ServerOptions opt;                      // loopback by default
//   opt.name = "store";
//   opt.listen_address = "127.0.0.1:50054";
//   StoreServiceImpl impl(&store);
//   ASSIGN_OR_RETURN(auto host, ServiceHost::BuildAndStart(opt, {&impl}));
//   return host->RunUntilSignal();          // blocks; SIGTERM drains in-flight calls
//
// Thread-safety: BuildAndStart / RunUntilSignal from one thread; Shutdown from any.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/common/security.h"

namespace concepttree::services {

struct ServerOptions {
  std::string name = "service";                  // for logs and the health service
  std::string listen_address = "127.0.0.1:0";   // port 0 = pick a free port
  int max_message_bytes = 64 << 20;
  int keepalive_time_ms = 20000;
  int keepalive_timeout_ms = 10000;
  int shutdown_grace_ms = 5000;
  bool log_requests = true;
  // Names reported SERVING by grpc.health.v1 besides "" (e.g. "concepttree.v1.StoreService").
  std::vector<std::string> health_names;
  // TLS and the per-RPC role check (security.h); plaintext when security.tls is empty.
  Security security;
};

class ServiceHost {
 public:
  static absl::StatusOr<std::unique_ptr<ServiceHost>> BuildAndStart(const ServerOptions& options,
                                                                    const std::vector<grpc::Service*>& services);
  ~ServiceHost();

  int port() const { return port_; }
  std::string address() const;
  grpc::Server* server() { return server_.get(); }

  // Marks the service NOT_SERVING, stops accepting calls and waits up to the grace
  // period for in-flight calls. Idempotent.
  void Shutdown();
  // Blocks until SIGTERM/SIGINT, runs `before_shutdown` (to end long calls, e.g. running
  // episodes, so the grace period is not spent on them), then shuts down gracefully.
  // Returns 0.
  int RunUntilSignal(const std::function<void()>& before_shutdown = {});

 private:
  ServiceHost() = default;
  ServerOptions options_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  std::atomic<bool> shut_down_{false};
};

// Blocks SIGTERM/SIGINT in the calling thread (call first thing in main, before any
// thread starts) so RunUntilSignal can wait for them.
void BlockTerminationSignals();
// Waits (with the signals blocked, BlockTerminationSignals) for SIGTERM or SIGINT; returns it.
int WaitForTerminationSignal();

// absl::Status -> grpc::Status with the same code and a message truncated to 1 KiB.
grpc::Status ToGrpcStatus(const absl::Status& s);
absl::Status FromGrpcStatus(const grpc::Status& s, const std::string& what);

// A client channel with the same message limits and keepalive as the servers, and this
// process's client credentials (SetClientSecurity; plaintext until set).
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, int max_message_bytes = 64 << 20);
// The same with explicit credentials (a process with two identities, e.g. robot and labeler).
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, const Security& security,
                                           int max_message_bytes = 64 << 20);
// Sets a deadline `ms` from now on a client context.
void SetDeadline(grpc::ClientContext* ctx, int ms);

// One JSON log line on stderr: {"ts":..., "service":..., <fields>}.
void LogLine(const std::string& service, const std::string& json_fields);

}  // namespace concepttree::services
