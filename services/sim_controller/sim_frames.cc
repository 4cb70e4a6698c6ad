#include "services/sim_controller/sim_frames.h"

#include "absl/strings/str_cat.h"
#include "common/image/image.h"

namespace concepttree::simctl {

absl::StatusOr<FrameEncoding> ParseFrameEncoding(const std::string& name) {
  if (name == "jpeg" || name == "jpg") return FrameEncoding::kJpeg;
  if (name == "png") return FrameEncoding::kPng;
  if (name == "raw") return FrameEncoding::kRaw;
  return absl::InvalidArgumentError(absl::StrCat("unknown frame encoding '", name, "' (jpeg, png or raw)"));
}

absl::StatusOr<v1::Frame> ToWireFrame(const CameraFrame& f, const std::string& robot_id, const std::string& camera_id,
                                      const WireFormat& format) {
  if (f.rgb.empty() || f.rgb.type() != CV_8UC3) return absl::InvalidArgumentError("camera frame is not CV_8UC3");
  v1::Frame out;
  out.set_robot_id(robot_id);
  out.set_camera_id(camera_id);
  out.set_episode_id(f.episode_id);
  out.set_sequence(f.sequence);
  if (f.step >= 0) out.set_step(f.step);
  if (f.window_index >= 0) out.set_window_index(f.window_index);
  out.mutable_capture_time()->set_seconds(f.capture_unix_ns / 1000000000);
  out.mutable_capture_time()->set_nanos(static_cast<int32_t>(f.capture_unix_ns % 1000000000));
  out.set_width(f.rgb.cols);
  out.set_height(f.rgb.rows);
  switch (format.encoding) {
    case FrameEncoding::kRaw: {
      const cv::Mat c = f.rgb.isContinuous() ? f.rgb : f.rgb.clone();
      out.set_image(reinterpret_cast<const char*>(c.data), c.total() * c.elemSize());
      out.set_encoding(v1::IMAGE_ENCODING_RAW_RGB8);
      break;
    }
    case FrameEncoding::kPng:
    case FrameEncoding::kJpeg: {
      image::EncodeOptions eo;
      eo.format = format.encoding == FrameEncoding::kPng ? image::ImageFormat::kPng : image::ImageFormat::kJpeg;
      eo.jpeg_quality = format.jpeg_quality;
      eo.png_compression = 1;
      auto bytes = image::EncodeImage(f.rgb, eo);
      if (!bytes.ok()) return bytes.status();
      out.set_image(std::move(*bytes));
      out.set_encoding(format.encoding == FrameEncoding::kPng ? v1::IMAGE_ENCODING_PNG : v1::IMAGE_ENCODING_JPEG);
      break;
    }
  }
  return out;
}

}  // namespace concepttree::simctl
