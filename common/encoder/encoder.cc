#include "common/encoder/encoder.h"

#include <cmath>
#include <utility>

#include "absl/strings/str_format.h"
#include "common/encoder/classic_encoder.h"
#include "common/encoder/onnx_encoder.h"
#include "common/util/status_macros.h"

namespace concepttree::encoder {

absl::StatusOr<std::vector<FeatureVector>> Encoder::EncodeBatch(
    const std::vector<cv::Mat>& rgb_images) const {
  std::vector<FeatureVector> out;
  out.reserve(rgb_images.size());
  for (size_t i = 0; i < rgb_images.size(); ++i) {
    absl::StatusOr<FeatureVector> f = Encode(rgb_images[i]);
    if (!f.ok()) {
      return absl::Status(f.status().code(),
                          absl::StrFormat("image %d of %d in the batch: %s", i,
                                          rgb_images.size(), f.status().message()));
    }
    out.push_back(*std::move(f));
  }
  return out;
}

absl::StatusOr<std::unique_ptr<Encoder>> CreateEncoder(const EncoderSpec& spec) {
  if (spec.kind == kClassicKind) {
    if (spec.input_size != 0 && spec.input_size != kClassicInputSide) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "the classic encoder works at %dx%d; EncoderSpec.input_size must be 0 or %d, "
          "got %d",
          kClassicInputSide, kClassicInputSide, kClassicInputSide, spec.input_size));
    }
    if (!spec.extra_input_sizes.empty()) {
      return absl::InvalidArgumentError(
          "the classic encoder reads one scale: EncoderSpec.extra_input_sizes must be empty");
    }
    if (!spec.model_path.empty() || !spec.output_layer.empty()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "the classic encoder takes no model: EncoderSpec.model_path='%s' and "
          "output_layer='%s' must be empty (did you mean kind \"onnx\"?)",
          spec.model_path, spec.output_layer));
    }
    return std::make_unique<ClassicEncoder>();
  }
  if (spec.kind == kOnnxKind) {
    ASSIGN_OR_RETURN(std::unique_ptr<OnnxEncoder> onnx, OnnxEncoder::Create(spec));
    return std::unique_ptr<Encoder>(std::move(onnx));
  }
  return absl::InvalidArgumentError(absl::StrFormat(
      "unknown encoder kind '%s'; expected \"%s\" or \"%s\"", spec.kind, kClassicKind,
      kOnnxKind));
}

void L2NormalizeInPlace(std::vector<float>& values) {
  double sum_sq = 0.0;
  for (float v : values) sum_sq += static_cast<double>(v) * v;
  if (sum_sq <= 0.0) return;
  const float inv = static_cast<float>(1.0 / std::sqrt(sum_sq));
  for (float& v : values) v *= inv;
}

std::string_view PoolingName(EncoderSpec::Pooling p) {
  switch (p) {
    case EncoderSpec::Pooling::kPyramid: return "pyramid";
    case EncoderSpec::Pooling::kGlobal: return "global";
    case EncoderSpec::Pooling::kFlatten: return "flatten";
  }
  return "?";
}

absl::StatusOr<EncoderSpec::Pooling> ParsePooling(std::string_view name) {
  for (auto p : {EncoderSpec::Pooling::kPyramid, EncoderSpec::Pooling::kGlobal, EncoderSpec::Pooling::kFlatten})
    if (name == PoolingName(p)) return p;
  return absl::InvalidArgumentError(
      absl::StrFormat("unknown pooling '%s' (pyramid, global or flatten)", name));
}

}  // namespace concepttree::encoder
