// concept_service: encoder + concept layer of the active model, over gRPC.
#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"
#include "services/common/store_model_source.h"
#include "services/concept/concept_service.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default 127.0.0.1:50052)");
ABSL_FLAG(std::string, store, "", "store service address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file");
ABSL_FLAG(int, deadline_ms, 0, "deadline of outgoing calls (default 10000)");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  absl::SetProgramUsageMessage("concept_service --listen 127.0.0.1:50052 --store 127.0.0.1:50054");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto cfg = cs::LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) {
    std::fprintf(stderr, "concept_service: %s\n", std::string(cfg.status().message()).c_str());
    return 2;
  }
  cs::ServerOptions opt = cs::ServerOptionsFrom(*cfg, "concept", cs::kDefaultConcept);
  if (!absl::GetFlag(FLAGS_listen).empty()) opt.listen_address = absl::GetFlag(FLAGS_listen);
  const std::vector<std::string> peer_addresses = {
      cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore),
  };
  if (auto s = cs::ApplyServiceSecurity(*cfg, peer_addresses, &opt); !s.ok()) {
    std::fprintf(stderr, "concept_service: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  opt.health_names = {"concepttree.v1.ConceptService"};
  const int deadline = absl::GetFlag(FLAGS_deadline_ms) > 0 ? absl::GetFlag(FLAGS_deadline_ms) : cs::ClientDeadlineMs(*cfg);
  auto store = std::shared_ptr<concepttree::v1::StoreService::StubInterface>(concepttree::v1::StoreService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore))));
  cs::StoreModelSource source(store, deadline);
  cs::ConceptEngine engine(&source);
  cs::ConceptServiceImpl impl(&engine, store, deadline);
  auto host = cs::ServiceHost::BuildAndStart(opt, {&impl});
  if (!host.ok()) {
    std::fprintf(stderr, "concept_service: %s\n", std::string(host.status().message()).c_str());
    return 1;
  }
  return (*host)->RunUntilSignal();
}
