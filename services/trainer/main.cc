// trainer_service: training jobs over gRPC.
#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"
#include "services/trainer/trainer_service.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default 127.0.0.1:50055)");
ABSL_FLAG(std::string, store, "", "store service address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, concept_service, "", "concept service address (default 127.0.0.1:50052)");
ABSL_FLAG(std::string, policy, "", "policy service address (default 127.0.0.1:50053)");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file");
ABSL_FLAG(int, deadline_ms, 0, "deadline of outgoing calls (default 10000)");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  absl::SetProgramUsageMessage("trainer_service --listen 127.0.0.1:50055 --store ... --concept_service ... --policy ...");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto cfg = cs::LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) {
    std::fprintf(stderr, "trainer_service: %s\n", std::string(cfg.status().message()).c_str());
    return 2;
  }
  cs::ServerOptions opt = cs::ServerOptionsFrom(*cfg, "trainer", cs::kDefaultTrainer);
  if (!absl::GetFlag(FLAGS_listen).empty()) opt.listen_address = absl::GetFlag(FLAGS_listen);
  const std::vector<std::string> peer_addresses = {
      cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore),
      cs::PeerAddress(absl::GetFlag(FLAGS_concept_service), cfg->peers().concept_service(), cs::kDefaultConcept),
      cs::PeerAddress(absl::GetFlag(FLAGS_policy), cfg->peers().policy(), cs::kDefaultPolicy),
  };
  if (auto s = cs::ApplyServiceSecurity(*cfg, peer_addresses, &opt); !s.ok()) {
    std::fprintf(stderr, "trainer_service: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  opt.health_names = {"concepttree.v1.TrainerService"};
  const int dl = absl::GetFlag(FLAGS_deadline_ms) > 0 ? absl::GetFlag(FLAGS_deadline_ms) : cs::ClientDeadlineMs(*cfg);
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore)));
  std::shared_ptr<v1::ConceptService::StubInterface> cstub = v1::ConceptService::NewStub(cs::MakeChannel(
      cs::PeerAddress(absl::GetFlag(FLAGS_concept_service), cfg->peers().concept_service(), cs::kDefaultConcept)));
  std::shared_ptr<v1::PolicyService::StubInterface> pstub = v1::PolicyService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_policy), cfg->peers().policy(), cs::kDefaultPolicy)));
  cs::TrainerEngine engine(cs::MakeGrpcTrainerBackend(store, cstub, pstub, dl));
  cs::TrainerServiceImpl impl(&engine);
  auto host = cs::ServiceHost::BuildAndStart(opt, {&impl});
  if (!host.ok()) {
    std::fprintf(stderr, "trainer_service: %s\n", std::string(host.status().message()).c_str());
    return 1;
  }
  const int rc = (*host)->RunUntilSignal();
  engine.Stop();
  return rc;
}
