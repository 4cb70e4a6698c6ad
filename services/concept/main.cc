// concept_service: encoder + concept layer of the active model, over gRPC.
#include "services/common/service_main.h"
#include "services/common/store_model_source.h"
#include "services/concept/concept_service.h"

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "concept");
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  cs::StoreModelSource source(store, m.deadline_ms());
  cs::ConceptEngine engine(&source);
  cs::ConceptServiceImpl impl(&engine, store, m.deadline_ms());
  return m.Serve({&impl});
}
