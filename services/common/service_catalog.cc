#include "services/common/service_catalog.h"

namespace concepttree::services {

const std::vector<ServiceEntry>& ServiceCatalog() {
  static const std::vector<ServiceEntry> catalog = {
      {"store", "store_service", kDefaultStore, "concepttree.v1.StoreService", "store", {}},
      {"concept", "concept_service", kDefaultConcept, "concepttree.v1.ConceptService", "concept_service", {"store"}},
      {"policy", "policy_service", kDefaultPolicy, "concepttree.v1.PolicyService", "policy", {"store", "concept"}},
      {"ingest", "ingest_service", kDefaultIngest, "concepttree.v1.IngestService", "ingest", {"store"}},
      {"trainer", "trainer_service", kDefaultTrainer, "concepttree.v1.TrainerService", "trainer",
       {"store", "concept", "policy"}},
      {"gateway", "gateway_service", kDefaultGateway, "concepttree.v1.GatewayService", "gateway",
       {"store", "policy", "ingest"}},
      {"labeler", "labeler_service", kDefaultLabeler, "concepttree.v1.LabelerService", "labeler", {"store"}},
  };
  return catalog;
}

const ServiceEntry* FindService(std::string_view name) {
  for (const ServiceEntry& e : ServiceCatalog())
    if (e.name == name) return &e;
  return nullptr;
}

bool IsPeerOfAService(std::string_view name) {
  for (const ServiceEntry& e : ServiceCatalog())
    for (const std::string& p : e.peers)
      if (p == name) return true;
  return false;
}

std::vector<std::string> PeerArguments(std::string_view name,
                                       const std::function<std::string(const std::string&)>& address_of) {
  std::vector<std::string> args;
  const ServiceEntry* self = FindService(name);
  if (self == nullptr) return args;
  for (const std::string& peer : self->peers) {
    const ServiceEntry* p = FindService(peer);
    args.push_back("--" + p->peer_flag);
    args.push_back(address_of(peer));
  }
  return args;
}

}  // namespace concepttree::services
