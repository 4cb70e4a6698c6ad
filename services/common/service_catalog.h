// The seven services in one table: name, binary, default address, gRPC service, and the
// services each one calls. Service mains, `ctree stack`, the tests' LocalStack and the
// deploy files take ports and peer flags from here (the deploy YAML by hand; see
// deploy/README.md), so a port or a peer is changed in one place.
//
//   const ServiceEntry& e = CatalogEntry("policy");      // e.binary == "policy_service"
//   PeerArguments("policy", address_of)                  // {"--store", ..., "--concept_service", ...}
//
// No gRPC here: the table is plain data for any program.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace concepttree::services {

inline constexpr char kDefaultIngest[] = "127.0.0.1:50051";
inline constexpr char kDefaultConcept[] = "127.0.0.1:50052";
inline constexpr char kDefaultPolicy[] = "127.0.0.1:50053";
inline constexpr char kDefaultStore[] = "127.0.0.1:50054";
inline constexpr char kDefaultTrainer[] = "127.0.0.1:50055";
inline constexpr char kDefaultGateway[] = "127.0.0.1:50056";
inline constexpr char kDefaultLabeler[] = "127.0.0.1:50057";

struct ServiceEntry {
  std::string name;             // "policy": logs, health, the default certificate name
  std::string binary;           // "policy_service"
  std::string default_address;  // "127.0.0.1:50053"
  std::string grpc_service;     // "concepttree.v1.PolicyService", reported SERVING by health
  std::string peer_flag;        // the flag a caller names it with: "policy" (--policy ADDR)
  std::vector<std::string> peers;  // names of the services it calls, e.g. {"store", "concept"}
};

// In start order: each service comes after the services it calls.
const std::vector<ServiceEntry>& ServiceCatalog();
// nullptr for a name that is not a service.
const ServiceEntry* FindService(std::string_view name);
// Whether some service calls service `name` (and so takes its --<peer_flag> address).
bool IsPeerOfAService(std::string_view name);

// The flags that give service `name` its peers' addresses, in catalog order:
// {"--store", address_of("store"), "--concept_service", address_of("concept"), ...}.
std::vector<std::string> PeerArguments(std::string_view name,
                                       const std::function<std::string(const std::string&)>& address_of);

}  // namespace concepttree::services
