// The start of every service's main(): flags, config, listen address, security, peers,
// signals; then serving until SIGTERM / SIGINT.
//
//   int main(int argc, char** argv) {
//     ServiceMain m(argc, argv, "policy");            // exits 2 on a bad flag or config
//     auto store = v1::StoreService::NewStub(m.Channel("store"));
//     PolicyServiceImpl impl(...);
//     return m.Serve({&impl});                        // blocks; drains calls on SIGTERM
//   }
//
// The flags every service shares: --listen, --config, --deadline_ms, one flag per peer it
// calls (--store, --concept_service, --policy, --ingest; service_catalog.h says which), and
// the security flags (security_flags.h). A peer flag for a service this one does not call
// is refused, so a wrong command line is not silently half-used. A peer's address is the
// flag, else the config's `peers`, else the catalog's default.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "concepttree/v1/config.pb.h"
#include "services/common/server.h"
#include "services/common/service_catalog.h"

namespace concepttree::services {

class ServiceMain {
 public:
  // Parses the command line (the program's own ABSL_FLAGs too), blocks SIGTERM/SIGINT,
  // loads --config and applies the shared flags. Any failure: "<binary>: <reason>" on
  // stderr and exit status 2. `service` is a name in ServiceCatalog().
  ServiceMain(int argc, char** argv, std::string_view service, std::string_view usage_extra = "");

  const v1::ServiceConfig& config() const { return config_; }
  const ServiceEntry& entry() const { return *entry_; }
  // What Serve starts the server with; adjust before Serve.
  ServerOptions& server() { return server_; }
  // Deadline of outgoing calls: --deadline_ms, else the config's, else 10 s.
  int deadline_ms() const { return deadline_ms_; }
  // The address of `peer` (a name in entry().peers) and a channel to it with this process's
  // credentials. A peer the catalog does not list for this service is a programming error:
  // Exit.
  std::string PeerAddress(std::string_view peer) const;
  std::shared_ptr<grpc::Channel> Channel(std::string_view peer) const;

  // Starts the server with `services`, waits for SIGTERM/SIGINT, runs `on_signal` (to end
  // long calls, e.g. running episodes), then shuts down within the grace period. Returns
  // the process's exit status: 0, or 1 when the server cannot start.
  int Serve(const std::vector<grpc::Service*>& services, const std::function<void()>& on_signal = {});

  // "<binary>: <message>" on stderr, then exit(code).
  [[noreturn]] void Exit(const absl::Status& status, int code) const;

 private:
  const ServiceEntry* entry_ = nullptr;
  v1::ServiceConfig config_;
  ServerOptions server_;
  int deadline_ms_ = 10000;
};

// The value of the peer-address flag --`flag` (the catalog's peer_flag: "store",
// "concept_service", ...); NOT_FOUND when no such flag is defined. The flags are defined in
// service_main.cc under the catalog's names; ServiceCatalog.EveryPeerFlagIsDefined pins that.
absl::StatusOr<std::string> PeerFlagValue(std::string_view flag);

}  // namespace concepttree::services
