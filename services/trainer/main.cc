// trainer_service: training jobs over gRPC.
#include "services/common/service_main.h"
#include "services/trainer/trainer_service.h"

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "trainer");
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  std::shared_ptr<v1::ConceptService::StubInterface> concept_stub = v1::ConceptService::NewStub(m.Channel("concept"));
  std::shared_ptr<v1::PolicyService::StubInterface> policy = v1::PolicyService::NewStub(m.Channel("policy"));
  cs::TrainerEngine engine(cs::MakeGrpcTrainerBackend(store, concept_stub, policy, m.deadline_ms()));
  cs::TrainerServiceImpl impl(&engine);
  const int rc = m.Serve({&impl});
  engine.Stop();
  return rc;
}
