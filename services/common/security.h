// Transport security of every ConceptTree server and client: mutual TLS with
// certificates from one CA, the per-RPC role check of access_policy.h on every
// call, and the plaintext mode that only a loopback-only stack may use.
//
//   ASSIGN_OR_RETURN(Security sec, LoadTlsDir("/etc/concepttree/certs",
//   "store")); ServerOptions opt; opt.security = sec;          // the server
//   checks every caller SetClientSecurity(sec);                          //
//   MakeChannel presents the same certificate
//
// A server with TLS asks every client for a certificate signed by its CA. A
// call with no certificate gets UNAUTHENTICATED, a role the method does not
// allow PERMISSION_DENIED, both before the handler runs (nothing changes), each
// logged as {"event":"security_denied"}. A certificate from another CA fails
// the handshake (UNAVAILABLE at the client).
//
// Thread-safety: SetClientSecurity once in main before threads start; the rest
// is pure or read-only.
#pragma once

#include <grpcpp/grpcpp.h>
#include <grpcpp/security/tls_certificate_provider.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/common/access_policy.h"

namespace concepttree::services {

// The CA that signs every peer, and this process's certificate and key: the PEM text as read
// (and checked) at start, and the files it came from. Servers and channels watch the files
// (gRPC's FileWatcherCertificateProvider, every --tls_refresh_s), so certificates replaced on
// disk are used for new connections without a restart. crl_dir: revocation lists, optional.
struct TlsCredentials {
  std::string ca_pem;
  std::string cert_pem;
  std::string key_pem;
  std::string ca_file;
  std::string cert_file;
  std::string key_file;
  std::string crl_dir;
  int refresh_s = 60;
  // One watcher of the three files, shared by every server and channel made from this value.
  std::shared_ptr<grpc::experimental::CertificateProviderInterface> files;
};

// tls empty: plaintext (only for a loopback stack run with --insecure, and
// in-process tests).
struct Security {
  std::optional<TlsCredentials> tls;
};

// Reads DIR/ca.pem, DIR/<identity>.pem and DIR/<identity>.key
// (scripts/make_certs.sh's layout).
absl::StatusOr<Security> LoadTlsDir(const std::string &dir, const std::string &identity);
absl::StatusOr<Security> LoadTlsFiles(const std::string &ca_file, const std::string &cert_file,
                                      const std::string &key_file, const std::string &crl_dir = "");
// How often the certificate files are re-read (LoadTlsDir / LoadTlsFiles after this call).
void SetTlsRefreshSeconds(int seconds);

// "127.0.0.1:50054", "localhost:1", "[::1]:2", "unix:/path": true;
// "0.0.0.0:50054", "store:50054": false.
bool IsLoopbackAddress(absl::string_view address);

// Plaintext is allowed only when asked for and every address (listen and peers)
// is loopback.
absl::Status CheckInsecureAllowed(const std::vector<std::string> &addresses);

// Server credentials: TLS with the role check, or insecure when `security` has
// no TLS.
std::shared_ptr<grpc::ServerCredentials> ServerCredentialsFor(const Security &security,
                                                              const std::string &service_name);
std::shared_ptr<grpc::ChannelCredentials> ChannelCredentialsFor(const Security &security);

// The credentials MakeChannel uses in this process (plaintext until set).
void SetClientSecurity(const Security &security);
Security ClientSecurity();

// The verified identity of the caller of a call on a TLS server; nullopt on a
// plaintext one.
std::optional<PeerIdentity> CallerIdentity(const grpc::ServerContextBase &ctx);

// For handlers of a robot's own streams: when the caller is a controller,
// `robot_id` must be the name on its certificate (PERMISSION_DENIED otherwise).
// Other roles pass.
absl::Status CheckRobotIsCaller(const grpc::ServerContextBase &ctx, absl::string_view robot_id);

// For operator actions that record who acted: on a TLS server the operator is
// the caller's certificate name; a request naming someone else is
// PERMISSION_DENIED; an empty one is filled in. On a plaintext server the
// request's value is kept.
absl::StatusOr<std::string> ActingOperator(const grpc::ServerContextBase &ctx, const std::string &requested);

}  // namespace concepttree::services
