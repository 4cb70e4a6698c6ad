#include "common/pipeline/encoder_record.h"

#include <filesystem>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/encoder/onnx_encoder.h"
#include "common/util/sha256.h"
#include "common/util/status_macros.h"

namespace concepttree::pipeline {
namespace {

bool IsClassic(const v1::EncoderInfo& info) {
  if (info.kind() != v1::ENCODER_KIND_UNSPECIFIED) return info.kind() == v1::ENCODER_KIND_CLASSIC;
  return info.id().empty() || info.id() == encoder::kClassicKind;  // files from before `kind`
}

bool FileHasHash(const std::string& path, const std::string& sha256) {
  const absl::StatusOr<std::string> got = util::Sha256OfFile(path);
  return got.ok() && *got == sha256;
}

absl::Status CopyTriple(const google::protobuf::RepeatedField<float>& from, const char* name,
                        std::array<float, 3>* to) {
  if (from.empty()) return absl::OkStatus();
  if (from.size() != 3)
    return absl::InvalidArgumentError(absl::StrCat("encoder.", name, " holds ", from.size(), " values, not 3"));
  for (int i = 0; i < 3; ++i) (*to)[i] = from[i];
  return absl::OkStatus();
}

absl::StatusOr<encoder::EncoderSpec> OnnxSpecOf(const v1::EncoderInfo& info, const std::vector<std::string>& model_dirs) {
  encoder::EncoderSpec spec;
  spec.kind = std::string(encoder::kOnnxKind);
  ASSIGN_OR_RETURN(spec.model_path, FindOnnxModel(info, model_dirs));
  spec.input_size = info.input_size() != 0 ? info.input_size() : encoder::kOnnxInputSizeOfUnrecordedModels;
  spec.extra_input_sizes.assign(info.extra_input_sizes().begin(), info.extra_input_sizes().end());
  spec.output_layer = info.output_layer();
  if (!info.pooling().empty()) {
    ASSIGN_OR_RETURN(spec.pooling, encoder::ParsePooling(info.pooling()));
  }
  RETURN_IF_ERROR(CopyTriple(info.mean(), "mean", &spec.mean));
  RETURN_IF_ERROR(CopyTriple(info.stddev(), "stddev", &spec.stddev));
  spec.l2_normalize = info.l2_normalize();
  spec.int8_output_scale = info.int8_output_scale();
  spec.int8_output_zero_point = info.int8_output_zero_point();
  // The file may have another name here: keep the id the model was trained with.
  spec.id = info.id();
  return spec;
}

}  // namespace

v1::EncoderInfo DescribeEncoder(const encoder::Encoder& enc, const encoder::EncoderSpec& spec) {
  v1::EncoderInfo info;
  info.set_id(enc.id());
  info.set_version(enc.version());
  info.set_dim(enc.dim());
  if (spec.kind != encoder::kOnnxKind) {
    info.set_kind(v1::ENCODER_KIND_CLASSIC);
    return info;
  }
  info.set_kind(v1::ENCODER_KIND_ONNX);
  info.set_model_path(spec.model_path);
  if (absl::StatusOr<std::string> sha = util::Sha256OfFile(spec.model_path); sha.ok()) info.set_model_sha256(*sha);
  // The resolved side, so a later change of the default does not change this model's encoder.
  info.set_input_size(spec.input_size != 0 ? spec.input_size : encoder::kOnnxDefaultInputSize);
  for (const int side : spec.extra_input_sizes) info.add_extra_input_sizes(side);
  info.set_output_layer(enc.output_layer());
  info.set_pooling(std::string(encoder::PoolingName(spec.pooling)));
  info.mutable_mean()->Add(spec.mean.begin(), spec.mean.end());
  info.mutable_stddev()->Add(spec.stddev.begin(), spec.stddev.end());
  info.set_l2_normalize(spec.l2_normalize);
  info.set_int8_output_scale(spec.int8_output_scale);
  info.set_int8_output_zero_point(spec.int8_output_zero_point);
  return info;
}

absl::StatusOr<std::string> FindOnnxModel(const v1::EncoderInfo& info, const std::vector<std::string>& model_dirs) {
  if (info.model_sha256().empty()) {
    if (info.model_path().empty()) return absl::InvalidArgumentError("the model's ONNX encoder names no file");
    return info.model_path();
  }
  std::vector<std::string> looked;
  if (!info.model_path().empty()) {
    if (FileHasHash(info.model_path(), info.model_sha256())) return info.model_path();
    looked.push_back(absl::StrCat("'", info.model_path(), "'"));
  }
  namespace fs = std::filesystem;
  for (const std::string& dir : model_dirs) {
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      if (it->path().extension() != ".onnx" || !it->is_regular_file(ec)) continue;
      if (FileHasHash(it->path().string(), info.model_sha256())) return it->path().string();
    }
    looked.push_back(absl::StrCat("*.onnx in '", dir, "'"));
  }
  return absl::NotFoundError(absl::StrCat(
      "the model's ONNX encoder file (SHA-256 ", info.model_sha256(), ", trained from '", info.model_path(),
      "') is not here: looked at ", looked.empty() ? std::string("nothing") : absl::StrJoin(looked, ", "),
      "; put the file in a directory named by --onnx_model_dir"));
}

absl::StatusOr<std::unique_ptr<encoder::Encoder>> EncoderForModel(const v1::EncoderInfo& info,
                                                                   const std::vector<std::string>& model_dirs) {
  encoder::EncoderSpec spec;
  if (!IsClassic(info)) {
    ASSIGN_OR_RETURN(spec, OnnxSpecOf(info, model_dirs));
  }
  ASSIGN_OR_RETURN(std::unique_ptr<encoder::Encoder> enc, encoder::CreateEncoder(spec));
  if (!info.version().empty() && enc->version() != info.version())
    return absl::FailedPreconditionError(absl::StrCat("the model was trained with encoder '", info.id(),
                                                      "' version ", info.version(), " but this build has version ",
                                                      enc->version(), "; retrain the model"));
  if (info.dim() != 0 && enc->dim() != info.dim())
    return absl::FailedPreconditionError(
        absl::StrCat("the model expects ", info.dim(), "-d features; encoder gives ", enc->dim()));
  return enc;
}

}  // namespace concepttree::pipeline
