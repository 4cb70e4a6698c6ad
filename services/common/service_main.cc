#include "services/common/service_main.h"

#include <cstdio>
#include <cstdlib>

#include <google/protobuf/descriptor.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default: the service's port on 127.0.0.1, 50051-50057)");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file (flags override it)");
ABSL_FLAG(int, deadline_ms, 0, "deadline of outgoing calls (default: the config's, else 10000)");
ABSL_FLAG(std::string, store, "", "store service address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, concept_service, "", "concept service address (default 127.0.0.1:50052)");
ABSL_FLAG(std::string, policy, "", "policy service address (default 127.0.0.1:50053)");
ABSL_FLAG(std::string, ingest, "", "ingest service address (default 127.0.0.1:50051)");

namespace concepttree::services {
namespace {


// The config's `peers.<flag>` (the Peers fields are named like the flags).
std::string ConfiguredPeer(const v1::ServiceConfig& cfg, const std::string& flag) {
  const auto* field = v1::Peers::descriptor()->FindFieldByName(flag);
  if (field == nullptr) return "";
  return cfg.peers().GetReflection()->GetString(cfg.peers(), field);
}

bool CallsPeer(const ServiceEntry& self, const std::string& peer_flag) {
  for (const std::string& p : self.peers)
    if (FindService(p)->peer_flag == peer_flag) return true;
  return false;
}

std::string Usage(const ServiceEntry& e, std::string_view extra) {
  std::string u = absl::StrCat(e.binary, " [--listen ", e.default_address, "] [--config FILE]");
  for (const std::string& p : e.peers) {
    const ServiceEntry* peer = FindService(p);
    absl::StrAppend(&u, " [--", peer->peer_flag, " ", peer->default_address, "]");
  }
  absl::StrAppend(&u, " (--tls_dir DIR | --insecure)");
  if (!extra.empty()) absl::StrAppend(&u, " ", std::string(extra));
  return u;
}

}  // namespace

absl::StatusOr<std::string> PeerFlagValue(std::string_view flag) {
  const absl::CommandLineFlag* f = absl::FindCommandLineFlag(absl::string_view(flag.data(), flag.size()));
  if (f == nullptr)
    return absl::NotFoundError(absl::StrCat("no flag --", std::string(flag), " is defined for a peer address"));
  return f->CurrentValue();
}

ServiceMain::ServiceMain(int argc, char** argv, std::string_view service, std::string_view usage_extra) {
  entry_ = FindService(service);
  if (entry_ == nullptr) {
    std::fprintf(stderr, "%.*s: not a service in the catalog\n", static_cast<int>(service.size()), service.data());
    std::exit(2);
  }
  absl::SetProgramUsageMessage(Usage(*entry_, usage_extra));
  // --help lists the shared flags (defined here and in security_flags.cc) with the main's own.
  absl::FlagsUsageConfig usage;
  usage.contains_help_flags = [](absl::string_view file) { return absl::StrContains(file, "services/"); };
  usage.contains_helpshort_flags = usage.contains_help_flags;
  absl::SetFlagsUsageConfig(usage);
  absl::ParseCommandLine(argc, argv);
  BlockTerminationSignals();

  std::string peer_flags;
  for (const std::string& p : entry_->peers) absl::StrAppend(&peer_flags, peer_flags.empty() ? "" : ", ", "--", FindService(p)->peer_flag);
  for (const ServiceEntry& peer : ServiceCatalog()) {
    if (!IsPeerOfAService(peer.name)) continue;
    const std::string& flag = peer.peer_flag;
    const absl::StatusOr<std::string> value = PeerFlagValue(flag);
    if (!value.ok()) Exit(value.status(), 2);
    if (!value->empty() && !CallsPeer(*entry_, flag))
      Exit(absl::InvalidArgumentError(absl::StrCat("--", flag, " is not used: ", entry_->binary,
                                                   " does not call that service (its peer flags: ",
                                                   peer_flags.empty() ? "none" : peer_flags, ")")),
           2);
  }
  auto cfg = LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) Exit(cfg.status(), 2);
  config_ = *std::move(cfg);
  server_ = ServerOptionsFrom(config_, entry_->name, entry_->default_address);
  if (!absl::GetFlag(FLAGS_listen).empty()) server_.listen_address = absl::GetFlag(FLAGS_listen);
  server_.health_names = {entry_->grpc_service};
  deadline_ms_ = absl::GetFlag(FLAGS_deadline_ms) > 0 ? absl::GetFlag(FLAGS_deadline_ms) : ClientDeadlineMs(config_);

  std::vector<std::string> peer_addresses;
  for (const std::string& p : entry_->peers) peer_addresses.push_back(PeerAddress(p));
  if (auto s = ApplyServiceSecurity(config_, peer_addresses, &server_); !s.ok()) Exit(s, 2);
}

std::string ServiceMain::PeerAddress(std::string_view peer) const {
  const ServiceEntry* p = FindService(peer);
  bool declared = false;
  for (const std::string& mine : entry_->peers) declared = declared || mine == peer;
  if (p == nullptr || !declared)
    Exit(absl::InternalError(absl::StrCat(std::string(peer), " is not a peer of ", entry_->name, " in the service catalog")), 1);
  return services::PeerAddress(PeerFlagValue(p->peer_flag).value_or(""), ConfiguredPeer(config_, p->peer_flag),
                               p->default_address);
}

std::shared_ptr<grpc::Channel> ServiceMain::Channel(std::string_view peer) const {
  return MakeChannel(PeerAddress(peer));
}

int ServiceMain::Serve(const std::vector<grpc::Service*>& services, const std::function<void()>& on_signal) {
  auto host = ServiceHost::BuildAndStart(server_, services);
  if (!host.ok()) {
    std::fprintf(stderr, "%s: %s\n", entry_->binary.c_str(), std::string(host.status().message()).c_str());
    return 1;
  }
  return (*host)->RunUntilSignal(on_signal);
}

void ServiceMain::Exit(const absl::Status& status, int code) const {
  std::fprintf(stderr, "%s: %s\n", entry_->binary.c_str(), std::string(status.message()).c_str());
  std::exit(code);
}

}  // namespace concepttree::services
