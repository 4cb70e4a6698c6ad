// policy_service: the tree policy over gRPC.
#include "absl/flags/flag.h"
#include "services/common/active_model_refresh.h"
#include "services/common/service_main.h"
#include "services/common/store_model_source.h"
#include "services/policy/policy_service.h"

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "policy");
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  std::shared_ptr<v1::ConceptService::StubInterface> concept_stub = v1::ConceptService::NewStub(m.Channel("concept"));
  cs::StoreModelSource source(store, m.deadline_ms());
  cs::PolicyEngine engine(cs::MakeGrpcPolicyBackend(&source, store, concept_stub, m.deadline_ms()));
  cs::PolicyServiceImpl impl(&engine);
  cs::ActiveModelRefresh refresh("policy", absl::GetFlag(FLAGS_model_refresh_ms), [&] { return engine.RefreshActive(); });
  return m.Serve({&impl});
}
