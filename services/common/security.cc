#include "services/common/security.h"

#include <grpc/grpc_security_constants.h>
#include <grpcpp/security/auth_metadata_processor.h>
#include <grpcpp/security/tls_certificate_verifier.h>
#include <grpcpp/security/tls_credentials_options.h>

#include <atomic>
#include <filesystem>
#include <mutex>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "services/common/log_fields.h"
#include "services/common/server.h"

namespace concepttree::services {
namespace {

absl::StatusOr<PeerIdentity> IdentityOf(const grpc::AuthContext &ctx) {
  const auto subjects = ctx.FindPropertyValues(GRPC_X509_SUBJECT_PROPERTY_NAME);
  if (subjects.empty() || !ctx.IsPeerAuthenticated())
    return absl::UnauthenticatedError(
        "no client certificate: this service "
        "needs one signed by the stack's CA");
  return IdentityFromSubject(absl::string_view(subjects.front().data(), subjects.front().size()));
}

// Runs before every call's handler on a TLS server: who is calling, and may
// that role call this method. A refusal ends the call with its status; the
// handler never runs.
class RoleCheck final : public grpc::AuthMetadataProcessor {
 public:
  explicit RoleCheck(std::string service) : service_(std::move(service)) {}
  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata &metadata, grpc::AuthContext *ctx, OutputMetadata *,
                       OutputMetadata *) override {
    std::string method;
    if (auto it = metadata.find(":path"); it != metadata.end()) method.assign(it->second.data(), it->second.size());
    const MethodAccess access = AccessFor(method);
    if (access.access == Access::kOpen) return grpc::Status::OK;
    const auto who = IdentityOf(*ctx);
    if (!who.ok()) return Deny(method, "", grpc::StatusCode::UNAUTHENTICATED, std::string(who.status().message()));
    if (access.access == Access::kUnknownMethod)
      return Deny(method, who->name, grpc::StatusCode::PERMISSION_DENIED,
                  absl::StrCat("method ", method, " is not in the access table"));
    if (!RoleMayCall(access, who->role)) {
      std::vector<std::string> allowed;
      for (Role r : access.roles) allowed.emplace_back(RoleName(r));
      return Deny(method, who->name, grpc::StatusCode::PERMISSION_DENIED,
                  absl::StrCat("role ", RoleName(who->role), " (", who->name, ") may not call ", method,
                               "; allowed: ", absl::StrJoin(allowed, ", ")));
    }
    return grpc::Status::OK;
  }

 private:
  grpc::Status Deny(const std::string &method, const std::string &who, grpc::StatusCode code,
                    const std::string &why) const {
    LogLine(service_, LogFields({{"event", "security_denied"},
                                 {"method", method},
                                 {"peer", who},
                                 {"code", static_cast<int>(code)},
                                 {"reason", why}}));
    return grpc::Status(code, why);
  }
  std::string service_;
};

std::mutex &ClientMutex() {
  static std::mutex mu;
  return mu;
}
Security &ClientSecurityStorage() {
  static Security s;
  return s;
}

}  // namespace

std::atomic<int> &TlsRefreshSeconds() {
  static std::atomic<int> s{60};
  return s;
}

void SetTlsRefreshSeconds(int seconds) { TlsRefreshSeconds() = seconds > 0 ? seconds : 60; }

absl::StatusOr<Security> LoadTlsFiles(const std::string &ca_file, const std::string &cert_file,
                                      const std::string &key_file, const std::string &crl_dir) {
  TlsCredentials t;
  const std::pair<const std::string *, std::string *> files[] = {
      {&ca_file, &t.ca_pem}, {&cert_file, &t.cert_pem}, {&key_file, &t.key_pem}};
  for (const auto &[path, out] : files) {
    if (path->empty()) return absl::InvalidArgumentError("TLS needs a CA file, a certificate file and a key file");
    auto text = util::ReadFile(*path);
    if (!text.ok()) return absl::NotFoundError(absl::StrCat("TLS: cannot read ", *path, ": ", text.status().message()));
    if (!absl::StrContains(*text, "-----BEGIN "))
      return absl::InvalidArgumentError(absl::StrCat("TLS: ", *path, " is not a PEM file"));
    *out = std::move(*text);
  }
  if (!crl_dir.empty() && !std::filesystem::is_directory(crl_dir))
    return absl::NotFoundError(absl::StrCat("TLS: the revocation list directory ", crl_dir, " does not exist"));
  t.ca_file = ca_file;
  t.cert_file = cert_file;
  t.key_file = key_file;
  t.crl_dir = crl_dir;
  t.refresh_s = TlsRefreshSeconds();
  t.files = std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(key_file, cert_file, ca_file,
                                                                                 t.refresh_s);
  Security s;
  s.tls = std::move(t);
  return s;
}

absl::StatusOr<Security> LoadTlsDir(const std::string &dir, const std::string &identity) {
  if (identity.empty()) return absl::InvalidArgumentError("TLS: an identity (certificate name) is required");
  const std::string crl = dir + "/crl";
  return LoadTlsFiles(dir + "/ca.pem", absl::StrCat(dir, "/", identity, ".pem"), absl::StrCat(dir, "/", identity, ".key"),
                      std::filesystem::is_directory(crl) ? crl : "");
}

bool IsLoopbackAddress(absl::string_view address) {
  if (absl::StartsWith(address, "unix:")) return true;
  absl::string_view host = address;
  if (absl::StartsWith(host, "ipv4:") || absl::StartsWith(host, "ipv6:")) host.remove_prefix(5);
  if (absl::StartsWith(host, "[")) {
    const size_t end = host.find(']');
    if (end == absl::string_view::npos) return false;
    host = host.substr(1, end - 1);
  } else if (const size_t colon = host.rfind(':'); colon != absl::string_view::npos) {
    host = host.substr(0, colon);
  }
  return host == "localhost" || host == "::1" || absl::StartsWith(host, "127.");
}

absl::Status CheckInsecureAllowed(const std::vector<std::string> &addresses) {
  for (const auto &a : addresses)
    if (!a.empty() && !IsLoopbackAddress(a))
      return absl::FailedPreconditionError(absl::StrCat("--insecure is only for a stack on loopback, and ", a,
                                                        " is not a loopback address; give --tls_dir "
                                                        "(certificates from scripts/make_certs.sh)"));
  return absl::OkStatus();
}

std::shared_ptr<grpc::ServerCredentials> ServerCredentialsFor(const Security &security,
                                                              const std::string &service_name) {
  if (!security.tls) return grpc::InsecureServerCredentials();
  const TlsCredentials &t = *security.tls;
  grpc::experimental::TlsServerCredentialsOptions o(t.files);
  o.watch_root_certs();
  o.watch_identity_key_cert_pairs();
  // Asked for and verified against the CA; a call without one is refused by RoleCheck with
  // UNAUTHENTICATED (a clearer status than a failed handshake).
  o.set_cert_request_type(GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY);
  if (!t.crl_dir.empty()) o.set_crl_directory(t.crl_dir);
  auto creds = grpc::experimental::TlsServerCredentials(o);
  creds->SetAuthMetadataProcessor(std::make_shared<RoleCheck>(service_name));
  return creds;
}

std::shared_ptr<grpc::ChannelCredentials> ChannelCredentialsFor(const Security &security) {
  if (!security.tls) return grpc::InsecureChannelCredentials();
  const TlsCredentials &t = *security.tls;
  grpc::experimental::TlsChannelCredentialsOptions o;
  if (t.cert_pem.empty()) {  // verify the server, present nothing (a test's anonymous client)
    o.set_certificate_provider(
        std::make_shared<grpc::experimental::StaticDataCertificateProvider>(t.ca_pem));
  } else {
    o.set_certificate_provider(t.files);
    o.watch_identity_key_cert_pairs();
  }
  o.watch_root_certs();
  o.set_verify_server_certs(true);
  o.set_certificate_verifier(std::make_shared<grpc::experimental::HostNameCertificateVerifier>());
  if (!t.crl_dir.empty()) o.set_crl_directory(t.crl_dir);
  return grpc::experimental::TlsCredentials(o);
}

void SetClientSecurity(const Security &security) {
  std::lock_guard<std::mutex> lock(ClientMutex());
  ClientSecurityStorage() = security;
}

Security ClientSecurity() {
  std::lock_guard<std::mutex> lock(ClientMutex());
  return ClientSecurityStorage();
}

std::optional<PeerIdentity> CallerIdentity(const grpc::ServerContextBase &ctx) {
  const auto auth = ctx.auth_context();
  if (!auth || auth->FindPropertyValues(GRPC_X509_SUBJECT_PROPERTY_NAME).empty()) return std::nullopt;
  auto id = IdentityOf(*auth);
  if (!id.ok()) return std::nullopt;
  return *id;
}

absl::Status CheckRobotIsCaller(const grpc::ServerContextBase &ctx, absl::string_view robot_id) {
  const auto who = CallerIdentity(ctx);
  if (!who || who->role != Role::kController || who->name == robot_id) return absl::OkStatus();
  return absl::PermissionDeniedError(
      absl::StrCat("controller ", who->name, " may only speak for its own robot, not '", robot_id, "'"));
}

absl::StatusOr<std::string> ActingOperator(const grpc::ServerContextBase &ctx, const std::string &requested) {
  const auto who = CallerIdentity(ctx);
  if (!who) return requested;
  if (requested.empty() || requested == who->name) return who->name;
  return absl::PermissionDeniedError(
      absl::StrCat("operator_id '", requested, "' is not the caller; the certificate names ", who->name));
}

}  // namespace concepttree::services
