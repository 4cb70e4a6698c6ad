#include "common/pipeline/frames.h"

#include "absl/strings/str_cat.h"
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

}  // namespace concepttree::pipeline
