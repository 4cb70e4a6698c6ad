// Frames as the services see them: a v1::Frame's image decoded and preprocessed to the
// 256x256 RGB input of the encoder (the encoder a model needs: encoder_record.h).
//
//   ASSIGN_OR_RETURN(PreparedFrame f, PrepareFrame(frame));   // decode + center-crop + resize
//
// Thread-safety: pure functions.
#pragma once


#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/image/image.h"
#include "concepttree/v1/common.pb.h"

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

}  // namespace concepttree::pipeline
