// Frames and encoders as the services see them: a v1::Frame's image decoded and
// preprocessed to the 256x256 RGB input of the encoder, and the encoder a model needs.
//
//   ASSIGN_OR_RETURN(PreparedFrame f, PrepareFrame(frame));   // decode + center-crop + resize
//   ASSIGN_OR_RETURN(auto enc, EncoderForModel(model.encoder()));
//   v1::EncoderInfo info = DescribeEncoder(*enc, spec);      // what a model file records
//
// Thread-safety: pure functions.
#pragma once

#include <memory>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/encoder/encoder.h"
#include "common/image/image.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/model.pb.h"

namespace concepttree::pipeline {

struct PreparedFrame {
  cv::Mat image;          // 256 x 256 RGB
  image::CropRect crop;   // in the source frame (identity when the frame was already 256x256)
  int source_width = 0;
  int source_height = 0;
};

// Decodes Frame.image by its encoding (PNG, JPEG, raw RGB8 with width/height) and
// applies the paper's preprocessing unless the image already is 256x256.
absl::StatusOr<PreparedFrame> PrepareFrame(const v1::Frame& frame);

// The encoder described by a model file; FailedPrecondition when this build's encoder of
// that id has another version than the model was trained with.
absl::StatusOr<std::unique_ptr<encoder::Encoder>> EncoderForModel(const v1::EncoderInfo& info);

// What a model file records of the encoder its features came from (the inverse of
// EncoderForModel: EncoderForModel(DescribeEncoder(*enc, spec)) builds the same encoder).
v1::EncoderInfo DescribeEncoder(const encoder::Encoder& enc, const encoder::EncoderSpec& spec);

}  // namespace concepttree::pipeline
