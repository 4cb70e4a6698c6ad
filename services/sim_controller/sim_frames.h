// Camera frames of the simulated cell as the ingest service receives them: a rendered
// 1280x720 RGB image with its stream metadata, encoded as a real camera would send it.
//
//   CameraFrame f{.rgb = renderer.Render(pose, key), .sequence = 42, .step = 3, .window_index = 0};
//   ASSIGN_OR_RETURN(v1::Frame wire, ToWireFrame(f, "panda-1", "side", {FrameEncoding::kJpeg, 90}));
//
// The closed-loop tests train on frames passed through the same function, so what the
// policy sees in training and in the loop went through the same codec.
//
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "concepttree/v1/common.pb.h"

namespace concepttree::simctl {

enum class FrameEncoding { kJpeg, kPng, kRaw };
// "jpeg", "png" or "raw"; InvalidArgument otherwise.
absl::StatusOr<FrameEncoding> ParseFrameEncoding(const std::string& name);

struct WireFormat {
  FrameEncoding encoding = FrameEncoding::kJpeg;
  int jpeg_quality = 90;
};

struct CameraFrame {
  cv::Mat rgb;              // 1280x720 CV_8UC3, RGB
  std::string episode_id;   // empty outside an episode's skill windows
  int64_t sequence = 0;     // per stream, +1 per frame
  int step = -1;            // skill-window step, or -1
  int window_index = -1;    // index inside the window (0 = decision frame), or -1
  int64_t capture_unix_ns = 0;
};

absl::StatusOr<v1::Frame> ToWireFrame(const CameraFrame& frame, const std::string& robot_id,
                                      const std::string& camera_id, const WireFormat& format);

}  // namespace concepttree::simctl
