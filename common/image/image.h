// Image adapter: encoded bytes / raw pixels in, validated RGB images out, plus
// the paper's preprocessing (App. H: 1280x720 side-camera frame -> centre crop
// to a square -> 256x256).
//
// *** CHANNEL ORDER: every cv::Mat this library returns or accepts is CV_8UC3 in
// *** RGB order (R = channel 0). OpenCV's codecs work in BGR; the conversion
// *** happens exactly once, inside DecodeImage / EncodeImage. Never call
// *** cv::imdecode / cv::imwrite on these images directly.
//
// Usage:
//   ASSIGN_OR_RETURN(cv::Mat rgb, image::DecodeImage(request.jpeg_bytes()));
//   ASSIGN_OR_RETURN(image::PreprocessedFrame frame, image::Preprocess(rgb));
//   // frame.image is 256x256 CV_8UC3 RGB; frame.crop says which square of the
//   // source it came from (x=280, y=0, side=720 for a 1280x720 frame).
//   ASSIGN_OR_RETURN(std::string png, image::EncodeImage(frame.image, {}));
//
// Decoded images that are not 3-channel colour are handled by
// DecodeOptions::channel_policy: by default grayscale is replicated to R=G=B
// and an alpha channel is dropped (not composited); kRejectNonRgb turns both
// into InvalidArgument. Raw pixel buffers (FromRawRgb8) must be 3-channel.
// Only samples of at most 8 bits are accepted (a 16-bit PNG or a 12-bit JPEG is refused from its header,
// before any pixel is decoded), and at most kDefaultMaxPixels pixels unless the caller
// allows more. EXIF orientation is not applied (camera frames are stored as captured).
//
// Thread-safety: all functions are free functions without shared state and may
// be called concurrently; a cv::Mat argument must not be written concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include <opencv2/core.hpp>

namespace concepttree::image {

// Side of the square frame the encoders see (paper App. H, Table "concept
// training": input resolution 256x256).
inline constexpr int kFrameSide = 256;

enum class ImageFormat { kUnknown, kPng, kJpeg };

// "png", "jpeg" or "unknown".
std::string_view ImageFormatName(ImageFormat format);

// Identifies PNG / JPEG from the leading magic bytes; kUnknown otherwise
// (including empty input).
ImageFormat DetectImageFormat(std::string_view encoded);

enum class ChannelPolicy {
  // Grayscale -> R=G=B, RGBA/BGRA -> alpha dropped (no compositing).
  kConvertToRgb,
  // Anything but 3-channel colour is InvalidArgument.
  kRejectNonRgb,
};

// 4 megapixels: the largest camera frame accepted by default (a 2560x1440 frame is 3.7 MP).
// Decoding one costs at most 12 MB of pixels.
inline constexpr int64_t kDefaultMaxPixels = int64_t{4} * 1000 * 1000;

struct DecodeOptions {
  ChannelPolicy channel_policy = ChannelPolicy::kConvertToRgb;
  // Refuse images whose header declares more pixels than this (protects the
  // services from decompression bombs). 0 disables the check.
  int64_t max_pixels = kDefaultMaxPixels;
};

// Decodes PNG or JPEG bytes into an owned CV_8UC3 RGB mat.
// Fails with InvalidArgument on: empty input, a format other than PNG/JPEG,
// a truncated stream (missing PNG IEND / JPEG EOI, chunk running past the end),
// a header declaring samples other than 8 bits, data the codec cannot decode, a
// non-RGB image under kRejectNonRgb, or more than max_pixels (both header checks
// come before decoding). The message names the problem and the offending values.
absl::StatusOr<cv::Mat> DecodeImage(std::string_view encoded,
                                    const DecodeOptions& options = {});
absl::StatusOr<cv::Mat> DecodeImage(const std::vector<uint8_t>& encoded,
                                    const DecodeOptions& options = {});

// Wraps a raw interleaved RGB8 buffer (row-major, no row padding) as an owned
// CV_8UC3 RGB mat (the bytes are copied). channels must be 3, width*height at most
// max_pixels and pixels.size() must equal width*height*channels; otherwise
// InvalidArgument.
absl::StatusOr<cv::Mat> FromRawRgb8(std::string_view pixels, int width,
                                    int height, int channels,
                                    int64_t max_pixels = kDefaultMaxPixels);

// Ok iff `rgb` is a non-empty CV_8UC3 mat. `what` names the argument in the
// error message ("frame", "image 3 of batch").
absl::Status ValidateRgb8(const cv::Mat& rgb, std::string_view what = "image");

struct EncodeOptions {
  ImageFormat format = ImageFormat::kPng;
  int jpeg_quality = 95;     // 0..100
  int png_compression = 3;   // 0..9 (speed / size trade-off)
};

// Encodes a CV_8UC3 RGB mat as PNG or JPEG bytes (converted to BGR for the
// codec internally). InvalidArgument for a non-RGB8 mat or bad options.
absl::StatusOr<std::string> EncodeImage(const cv::Mat& rgb,
                                        const EncodeOptions& options = {});

// A square region of a source image, in source pixel coordinates.
struct CropRect {
  int x = 0;
  int y = 0;
  int side = 0;
  friend bool operator==(const CropRect&, const CropRect&) = default;
};

// The largest centred square: side = min(width, height),
// x = (width - side) / 2, y = (height - side) / 2 (rounded down).
// InvalidArgument unless width > 0 and height > 0.
absl::StatusOr<CropRect> ComputeCenterCrop(int width, int height);

// Copies the centred square out of `rgb` (owned, continuous).
absl::StatusOr<cv::Mat> CenterCrop(const cv::Mat& rgb, CropRect* crop = nullptr);

// Resizes to side x side: cv::INTER_AREA when shrinking (anti-aliased, the
// usual choice for downsampling camera frames), cv::INTER_LINEAR when
// enlarging, a copy when the size already matches.
absl::StatusOr<cv::Mat> ResizeSquare(const cv::Mat& rgb, int side);

struct PreprocessOptions {
  int output_side = kFrameSide;
};

struct PreprocessedFrame {
  cv::Mat image;        // output_side x output_side, CV_8UC3, RGB, owned
  CropRect crop;        // the square of the source that was kept
  cv::Size source_size; // width x height of the input
};

// Paper App. H preprocessing: centre crop to a square, then resize.
absl::StatusOr<PreprocessedFrame> Preprocess(const cv::Mat& rgb,
                                             const PreprocessOptions& options = {});

}  // namespace concepttree::image
