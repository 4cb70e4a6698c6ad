#include "services/common/security_flags.h"

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"

ABSL_FLAG(std::string, tls_dir, "",
          "mutual TLS: DIR/ca.pem, DIR/<identity>.pem, DIR/<identity>.key "
          "(scripts/make_certs.sh DIR)");
ABSL_FLAG(std::string, identity, "", "certificate name in --tls_dir (default: this program's service name)");
ABSL_FLAG(int, tls_refresh_s, 60,
          "how often the TLS certificate, key and CA files are re-read: replaced files are used "
          "for new connections without a restart");
ABSL_FLAG(bool, insecure, false,
          "plaintext without authentication; refused unless every address is "
          "loopback");

namespace concepttree::services {

absl::StatusOr<Security> SecurityFromFlags(const v1::ServiceConfig &cfg, const std::string &default_identity,
                                           const std::vector<std::string> &addresses) {
  const std::string dir = absl::GetFlag(FLAGS_tls_dir);
  const auto &files = cfg.server().tls();
  const bool configured = !files.ca_file().empty() || !files.cert_file().empty() || !files.key_file().empty();
  const bool insecure = absl::GetFlag(FLAGS_insecure);
  if (insecure && (!dir.empty() || configured))
    return absl::InvalidArgumentError(
        "--insecure and TLS certificates (--tls_dir or server.tls) contradict "
        "each other");
  if (insecure) {
    if (auto s = CheckInsecureAllowed(addresses); !s.ok()) return s;
    return Security{};
  }
  if (!dir.empty() && configured)
    return absl::InvalidArgumentError(
        "give TLS certificates either with --tls_dir or in the config's "
        "server.tls");
  SetTlsRefreshSeconds(absl::GetFlag(FLAGS_tls_refresh_s));
  if (!dir.empty()) {
    const std::string identity =
        absl::GetFlag(FLAGS_identity).empty() ? default_identity : absl::GetFlag(FLAGS_identity);
    return LoadTlsDir(dir, identity);
  }
  if (configured) return LoadTlsFiles(files.ca_file(), files.cert_file(), files.key_file(), files.crl_dir());
  return absl::FailedPreconditionError(
      "no TLS certificates: give --tls_dir DIR (make them with "
      "scripts/make_certs.sh DIR) or the config's "
      "server.tls, or --insecure for a stack that stays on loopback");
}

}  // namespace concepttree::services

#include "services/common/server.h"

namespace concepttree::services {

absl::StatusOr<Security> ClientSecurityFromFlags(const std::string &identity, bool use_identity_flag) {
  const std::string dir = absl::GetFlag(FLAGS_tls_dir);
  if (dir.empty()) return Security{};
  SetTlsRefreshSeconds(absl::GetFlag(FLAGS_tls_refresh_s));
  const std::string flag = absl::GetFlag(FLAGS_identity);
  return LoadTlsDir(dir, use_identity_flag && !flag.empty() ? flag : identity);
}

absl::Status ApplyServiceSecurity(const v1::ServiceConfig &cfg, const std::vector<std::string> &peer_addresses,
                                  ServerOptions *server) {
  std::vector<std::string> addresses = peer_addresses;
  addresses.push_back(server->listen_address);
  auto security = SecurityFromFlags(cfg, server->name, addresses);
  if (!security.ok()) return security.status();
  server->security = *security;
  SetClientSecurity(*security);
  return absl::OkStatus();
}

}  // namespace concepttree::services
