// The security flags every service main shares, and the one call that turns
// them (with the config's `server.tls`) into the process's Security:
//
//   --tls_dir DIR    mutual TLS with DIR/ca.pem, DIR/<identity>.pem,
//   DIR/<identity>.key
//   --identity NAME  the certificate to use (default: the service's name, e.g.
//   "store")
//   --insecure       plaintext, accepted only when every address is loopback
//
//   ASSIGN_OR_RETURN(Security sec, SecurityFromFlags(cfg, "store", {listen,
//   peer1, ...})); server.security = sec; SetClientSecurity(sec);
//
// With neither TLS files nor --insecure the service refuses to start and says
// why.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "concepttree/v1/config.pb.h"
#include "services/common/security.h"

namespace concepttree::services {

absl::StatusOr<Security> SecurityFromFlags(const v1::ServiceConfig &cfg, const std::string &default_identity,
                                           const std::vector<std::string> &addresses);

}  // namespace concepttree::services

namespace concepttree::services {
struct ServerOptions;
// For a client program (sim_controller): TLS from --tls_dir when it is given,
// else plaintext. The certificate is --identity when given and
// `use_identity_flag`, else `identity`.
absl::StatusOr<Security> ClientSecurityFromFlags(const std::string &identity, bool use_identity_flag = true);
// SecurityFromFlags for a service (identity default: server->name): sets
// server->security and the credentials of this process's calls to its peers.
absl::Status ApplyServiceSecurity(const v1::ServiceConfig &cfg, const std::vector<std::string> &peer_addresses,
                                  ServerOptions *server);
}  // namespace concepttree::services
