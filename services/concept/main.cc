// concept_service: encoder + concept layer of the active model, over gRPC.
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_split.h"
#include "services/common/active_model_refresh.h"
#include "services/common/service_main.h"
#include "services/common/store_model_source.h"
#include "services/concept/concept_service.h"

ABSL_FLAG(std::string, onnx_model_dir, "",
          "comma-separated directories where a model's ONNX encoder file is found by its SHA-256 when it is "
          "not at the path the model was trained from");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "concept");
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  cs::StoreModelSource source(store, m.deadline_ms());
  const std::vector<std::string> onnx_model_dirs =
      absl::StrSplit(absl::GetFlag(FLAGS_onnx_model_dir), ',', absl::SkipEmpty());
  cs::ConceptEngine engine(&source, onnx_model_dirs);
  cs::ConceptServiceImpl impl(&engine, store, m.deadline_ms());
  cs::ActiveModelRefresh refresh("concept", absl::GetFlag(FLAGS_model_refresh_ms), [&] { return engine.RefreshActive(); });
  return m.Serve({&impl});
}
