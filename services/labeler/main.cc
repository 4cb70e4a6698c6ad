// labeler_service: concept labels from an OpenAI-compatible VLM (services/labeler/labeler_core.h).
#include "services/common/service_main.h"
#include "services/labeler/labeler_service.h"

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "labeler");
  cs::LabelerEngine engine(cs::MakeGrpcLabelerBackend(v1::StoreService::NewStub(m.Channel("store")), m.deadline_ms()));
  cs::LabelerServiceImpl impl(&engine);
  const int rc = m.Serve({&impl}, [&] { engine.Stop(); });
  engine.Stop();
  return rc;
}
