// The concept engine: the active model's encoder and concept layer per task, swapped
// atomically when a new model is activated. Requests in flight keep the model they
// started with (shared_ptr), so a switch never fails or drops one.
//
//   ConceptEngine engine(&model_source);
//   ASSIGN_OR_RETURN(auto r, engine.Infer(frame, "heat-bread", /*version=*/""));
//
// Thread-safety: all methods are thread-safe.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/encoder/encoder.h"
#include "common/pipeline/concept_tree.h"
#include "concepttree/v1/common.pb.h"
#include "services/common/active_models.h"
#include "services/common/model_source.h"

namespace concepttree::services {

struct ConceptModel {
  std::string version;
  std::string task;
  std::unique_ptr<encoder::Encoder> encoder;
  pipeline::ConceptTreePolicy policy;
};

struct InferResult {
  v1::ConceptVector concepts;
  std::string model_version;
  v1::DecisionTimings timings;  // decode_ms, encode_ms, concept_layer_ms
};

class ConceptEngine {
 public:
  // `onnx_model_dirs`: where a model's ONNX encoder file is looked for by its SHA-256 when it
  // is not at the path it was trained from (pipeline::FindOnnxModel).
  explicit ConceptEngine(ModelSource* source, std::vector<std::string> onnx_model_dirs = {})
      : onnx_model_dirs_(std::move(onnx_model_dirs)),
        models_(source, [this](const v1::GetModelResponse& m) { return Build(m); }, 8) {}

  // version empty: the task's active model (loaded on first use).
  absl::StatusOr<std::shared_ptr<const ConceptModel>> Model(const std::string& task, const std::string& version) {
    return models_.Get(task, version);
  }
  // Re-reads the task's active model from the source and swaps it in (ReloadModel).
  absl::StatusOr<std::shared_ptr<const ConceptModel>> Reload(const std::string& task) { return models_.Reload(task); }
  // Follows an activation made through another replica (ActiveModelRefresh, every replica).
  RefreshResult RefreshActive() { return models_.RefreshActive(); }

  absl::StatusOr<InferResult> Infer(const v1::Frame& frame, const std::string& task, const std::string& version);

 private:
  absl::StatusOr<std::shared_ptr<const ConceptModel>> Build(const v1::GetModelResponse& m);

  const std::vector<std::string> onnx_model_dirs_;
  ActiveModels<ConceptModel> models_;
};

// c -> ConceptVector with names.
v1::ConceptVector ToConceptVector(const Eigen::VectorXd& c, const pipeline::ConceptTreePolicy& policy);

}  // namespace concepttree::services
