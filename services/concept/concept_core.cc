#include "services/concept/concept_core.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/pipeline/encoder_record.h"
#include "common/pipeline/frames.h"
#include "common/util/elapsed.h"
#include "common/util/status_macros.h"

namespace concepttree::services {

v1::ConceptVector ToConceptVector(const Eigen::VectorXd& c, const pipeline::ConceptTreePolicy& policy) {
  v1::ConceptVector v;
  for (int k = 0; k < c.size(); ++k) {
    v.add_values(c(k));
    v.add_names(policy.concept_names()[k]);
  }
  v.set_task(policy.model().concept_set().task());
  v.set_concept_set_version(policy.model().concept_set().version());
  return v;
}

absl::StatusOr<std::shared_ptr<const ConceptModel>> ConceptEngine::Build(const v1::GetModelResponse& m) {
  auto cm = std::make_shared<ConceptModel>();
  cm->version = m.info().model_version();
  cm->task = m.info().task();
  ASSIGN_OR_RETURN(cm->policy, pipeline::ConceptTreePolicy::Load(m.model()));
  if (!cm->policy.has_concept_layer())
    return absl::FailedPreconditionError(
        absl::StrCat("model ", cm->version, " has no concept layer; it cannot infer concepts from frames"));
  ASSIGN_OR_RETURN(cm->encoder, pipeline::EncoderForModel(m.model().encoder(), onnx_model_dirs_));
  return std::shared_ptr<const ConceptModel>(std::move(cm));
}

absl::StatusOr<InferResult> ConceptEngine::Infer(const v1::Frame& frame, const std::string& task,
                                                 const std::string& version) {
  using Clock = std::chrono::steady_clock;
  ASSIGN_OR_RETURN(auto model, Model(task, version));
  const auto t0 = Clock::now();
  ASSIGN_OR_RETURN(pipeline::PreparedFrame f, pipeline::PrepareFrame(frame));
  const auto t1 = Clock::now();
  ASSIGN_OR_RETURN(encoder::FeatureVector h, model->encoder->Encode(f.image));
  const auto t2 = Clock::now();
  ASSIGN_OR_RETURN(Eigen::VectorXd c, model->policy.Concepts(h.values));
  InferResult r;
  r.timings.set_decode_ms(util::Milliseconds(t1 - t0));
  r.timings.set_encode_ms(util::Milliseconds(t2 - t1));
  r.timings.set_concept_layer_ms(util::MillisecondsSince(t2));
  r.concepts = ToConceptVector(c, model->policy);
  r.model_version = model->version;
  return r;
}

}  // namespace concepttree::services
