// Who may call what: the roles of ConceptTree's peers and the per-RPC table the
// servers enforce (services/common/security.cc runs it on every call of a TLS
// server).
//
//   viewer      reads: audit, explain, export, list, watch, health of the stack
//   operator    everything a viewer may, and acts: run, step, approve,
//   override, pause,
//               e-stop and its reset, train, activate, label, import
//   controller  a robot: its own controller stream and its own camera stream
//   (the robot id
//               comes from its certificate, checked by the gateway and ingest
//               handlers)
//   service     another ConceptTree service (service-to-service calls)
//
// A peer's identity is its client certificate's subject: OU = role, CN = name
// (scripts/make_certs.sh issues them). A method missing from the table is
// refused for every role (fail closed); grpc.health is open to anyone,
// reflection to any authenticated peer.
//
// Thread-safety: pure functions.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace concepttree::services {

enum class Role { kViewer, kOperator, kController, kService };

absl::string_view RoleName(Role r);
absl::StatusOr<Role> ParseRole(absl::string_view name);

struct PeerIdentity {
  Role role = Role::kViewer;
  std::string name;  // the certificate's CN: an operator's name, a robot id, a
                     // service name
};

// From an RFC 2253 subject as gRPC reports it
// ("CN=alice,OU=operator,O=ConceptTree"). Refused (with the reason) when OU or
// CN is missing, OU is not a role, or CN is not an id.
absl::StatusOr<PeerIdentity> IdentityFromSubject(absl::string_view subject);

enum class Access {
  kOpen,           // no credential needed (grpc.health)
  kAuthenticated,  // any verified peer (reflection)
  kRoles,          // only the roles listed
  kUnknownMethod,  // not in the table: refused
};

struct MethodAccess {
  Access access = Access::kUnknownMethod;
  std::vector<Role> roles;
};

// `method` is the gRPC path, "/concepttree.v1.StoreService/PutLabels".
MethodAccess AccessFor(absl::string_view method);
bool RoleMayCall(const MethodAccess &access, Role role);

// Every method the table names (for tests that check it covers the protos).
std::vector<std::string> MethodsInAccessTable();

}  // namespace concepttree::services
