#include "common/pipeline/frames.h"

#include "absl/strings/str_cat.h"
#include "common/encoder/onnx_encoder.h"
#include "common/util/status_macros.h"

namespace concepttree::pipeline {

absl::StatusOr<PreparedFrame> PrepareFrame(const v1::Frame& frame) {
  if (frame.image().empty()) return absl::InvalidArgumentError("frame has no image bytes");
  cv::Mat rgb;
  switch (frame.encoding()) {
    case v1::IMAGE_ENCODING_PNG:
    case v1::IMAGE_ENCODING_JPEG: {
      ASSIGN_OR_RETURN(rgb, image::DecodeImage(std::string_view(frame.image())));
      break;
    }
    case v1::IMAGE_ENCODING_RAW_RGB8: {
      ASSIGN_OR_RETURN(rgb, image::FromRawRgb8(std::string_view(frame.image()), frame.width(), frame.height(), 3));
      break;
    }
    default:
      return absl::InvalidArgumentError(absl::StrCat("frame has unsupported image encoding ",
                                                     static_cast<int>(frame.encoding()),
                                                     " (use PNG, JPEG or RAW_RGB8)"));
  }
  PreparedFrame out;
  out.source_width = rgb.cols;
  out.source_height = rgb.rows;
  if (rgb.cols == image::kFrameSide && rgb.rows == image::kFrameSide) {
    out.image = rgb;
    out.crop = {0, 0, image::kFrameSide};
    return out;
  }
  ASSIGN_OR_RETURN(image::PreprocessedFrame p, image::Preprocess(rgb));
  out.image = p.image;
  out.crop = p.crop;
  return out;
}

absl::StatusOr<std::unique_ptr<encoder::Encoder>> EncoderForModel(const v1::EncoderInfo& info) {
  encoder::EncoderSpec spec;
  if (info.id().empty() || info.id() == "classic") {
    spec.kind = "classic";
  } else {
    spec.kind = "onnx";
    spec.model_path = info.model_path();
    spec.input_size = info.input_size() != 0 ? info.input_size() : encoder::kOnnxInputSizeOfUnrecordedModels;
    spec.extra_input_sizes.assign(info.extra_input_sizes().begin(), info.extra_input_sizes().end());
    spec.output_layer = info.output_layer();
    if (!info.pooling().empty()) {
      ASSIGN_OR_RETURN(spec.pooling, encoder::ParsePooling(info.pooling()));
    }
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

v1::EncoderInfo DescribeEncoder(const encoder::Encoder& enc, const encoder::EncoderSpec& spec) {
  v1::EncoderInfo info;
  info.set_id(enc.id());
  info.set_version(enc.version());
  info.set_dim(enc.dim());
  if (spec.kind == encoder::kOnnxKind) {
    info.set_model_path(spec.model_path);
    // The resolved side, so a later change of the default does not change this model's encoder.
    info.set_input_size(spec.input_size != 0 ? spec.input_size : encoder::kOnnxDefaultInputSize);
    for (const int side : spec.extra_input_sizes) info.add_extra_input_sizes(side);
    info.set_output_layer(enc.output_layer());
    info.set_pooling(std::string(encoder::PoolingName(spec.pooling)));
  }
  return info;
}

}  // namespace concepttree::pipeline
