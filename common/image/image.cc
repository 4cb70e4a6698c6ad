#include "common/image/image.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace concepttree::image {
namespace {

// What the container structure says about an encoded image, before decoding.
struct HeaderInfo {
  int width = 0;
  int height = 0;
  int bits_per_sample = 0;  // PNG IHDR bit depth, JPEG frame-header precision
};

uint32_t ReadBe16(const unsigned char* p) {
  return (uint32_t{p[0]} << 8) | uint32_t{p[1]};
}
uint32_t ReadBe32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) |
         (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

// Walks the PNG chunk list up to IEND. libpng alone reports truncation only
// as a generic read error (and prints to stderr), so the container is checked
// here to give an actionable message.
absl::StatusOr<HeaderInfo> CheckPngStructure(std::string_view data) {
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  const size_t n = data.size();
  size_t pos = sizeof(kPngSignature);
  HeaderInfo info;
  bool first = true;
  while (true) {
    if (pos + 8 > n) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "PNG data is truncated: %d bytes end at offset %d inside or before a "
          "chunk header, and no IEND chunk was found",
          n, pos));
    }
    const uint32_t length = ReadBe32(p + pos);
    const std::string type(reinterpret_cast<const char*>(p + pos + 4), 4);
    const bool type_ok = std::all_of(type.begin(), type.end(), [](char c) {
      return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
    });
    if (!type_ok || length > 0x7fffffffu) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "PNG data is corrupt: invalid chunk header at offset %d (type bytes "
          "'%s', length %u)",
          pos, absl::CHexEscape(type), length));
    }
    if (first) {
      if (type != "IHDR" || length != 13) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "PNG data is corrupt: first chunk must be IHDR of 13 bytes, found "
            "'%s' of %u bytes",
            absl::CHexEscape(type), length));
      }
    }
    if (size_t{length} + 12 > n - pos) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "PNG data is truncated: chunk '%s' at offset %d declares %u data "
          "bytes but only %d bytes remain (total %d bytes)",
          type, pos, length, n - pos - 8, n));
    }
    if (first) {
      info.width = static_cast<int>(std::min<uint32_t>(ReadBe32(p + pos + 8), 0x7fffffff));
      info.height = static_cast<int>(std::min<uint32_t>(ReadBe32(p + pos + 12), 0x7fffffff));
      info.bits_per_sample = p[pos + 16];
      first = false;
    }
    if (type == "IEND") return info;
    pos += size_t{length} + 12;
  }
}

bool IsJpegSof(unsigned char marker) {
  return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
         marker != 0xCC;
}

// Walks the JPEG marker segments and entropy-coded scans up to EOI. libjpeg
// decodes a truncated file "successfully" (grey bottom rows, one warning on
// stderr), so truncation has to be detected from the structure.
// Long by design: a JPEG marker walk, one marker kind after another.
absl::StatusOr<HeaderInfo> CheckJpegStructure(std::string_view data) {
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  const size_t n = data.size();
  size_t pos = 2;  // after SOI (FF D8)
  HeaderInfo info;
  bool have_sof = false;
  auto truncated = [&](std::string_view where) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "JPEG data is truncated: the %d bytes end %s before the end-of-image "
        "marker (FF D9)",
        n, where));
  };
  while (true) {
    if (pos >= n) return truncated("between segments");
    if (p[pos] != 0xFF) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "JPEG data is corrupt: expected a marker (0xFF) at offset %d, found "
          "0x%02X",
          pos, p[pos]));
    }
    while (pos < n && p[pos] == 0xFF) ++pos;  // fill bytes
    if (pos >= n) return truncated("inside a marker");
    const unsigned char marker = p[pos++];
    if (marker == 0xD9) {
      if (!have_sof) {
        return absl::InvalidArgumentError(
            "JPEG data is corrupt: end-of-image reached without a frame header "
            "(SOF)");
      }
      return info;
    }
    if ((marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) continue;
    if (marker == 0x00 || marker == 0xD8) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "JPEG data is corrupt: unexpected marker 0xFF%02X at offset %d", marker,
          pos - 2));
    }
    if (pos + 2 > n) return truncated("inside a segment length");
    const size_t length = ReadBe16(p + pos);
    if (length < 2) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "JPEG data is corrupt: segment 0xFF%02X at offset %d has length %d",
          marker, pos - 2, length));
    }
    if (length > n - pos) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "JPEG data is truncated: segment 0xFF%02X at offset %d declares %d "
          "bytes but only %d remain (total %d bytes)",
          marker, pos - 2, length, n - pos, n));
    }
    if (IsJpegSof(marker)) {
      if (length < 8) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "JPEG data is corrupt: frame header 0xFF%02X is only %d bytes", marker,
            length));
      }
      info.bits_per_sample = p[pos + 2];
      info.height = static_cast<int>(ReadBe16(p + pos + 3));
      info.width = static_cast<int>(ReadBe16(p + pos + 5));
      have_sof = true;
    }
    pos += length;
    if (marker == 0xDA) {
      // Entropy-coded data: runs until a marker other than a stuffed byte
      // (FF 00) or a restart marker (FF D0..D7).
      while (true) {
        if (pos >= n) return truncated("inside compressed scan data");
        if (p[pos] != 0xFF) {
          ++pos;
          continue;
        }
        if (pos + 1 >= n) return truncated("inside compressed scan data");
        const unsigned char next = p[pos + 1];
        if (next == 0x00 || (next >= 0xD0 && next <= 0xD7)) {
          pos += 2;
        } else if (next == 0xFF) {
          ++pos;
        } else {
          break;  // a real marker starts at pos
        }
      }
    }
  }
}

std::string MatDescription(const cv::Mat& m) {
  return absl::StrFormat("%dx%d %s (%d channels)", m.cols, m.rows,
                         cv::typeToString(m.type()), m.channels());
}

}  // namespace

std::string_view ImageFormatName(ImageFormat format) {
  switch (format) {
    case ImageFormat::kPng:
      return "png";
    case ImageFormat::kJpeg:
      return "jpeg";
    case ImageFormat::kUnknown:
      break;
  }
  return "unknown";
}

ImageFormat DetectImageFormat(std::string_view encoded) {
  const auto* p = reinterpret_cast<const unsigned char*>(encoded.data());
  if (encoded.size() >= sizeof(kPngSignature) &&
      std::equal(std::begin(kPngSignature), std::end(kPngSignature), p)) {
    return ImageFormat::kPng;
  }
  if (encoded.size() >= 3 && p[0] == 0xFF && p[1] == 0xD8 && p[2] == 0xFF) {
    return ImageFormat::kJpeg;
  }
  return ImageFormat::kUnknown;
}

// Long by design: decoding with every refusal (size, format, dimensions, channels) checked in the
// order the bytes are read.
absl::StatusOr<cv::Mat> DecodeImage(const std::vector<uint8_t>& encoded,
                                    const DecodeOptions& options) {
  return DecodeImage(
      std::string_view(reinterpret_cast<const char*>(encoded.data()), encoded.size()),
      options);
}

absl::StatusOr<cv::Mat> DecodeImage(std::string_view encoded,
                                    const DecodeOptions& options) {
  if (encoded.empty()) {
    return absl::InvalidArgumentError("image data is empty (0 bytes); expected PNG or JPEG");
  }
  if (encoded.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "image data is %d bytes; at most %d bytes are supported", encoded.size(),
        std::numeric_limits<int>::max()));
  }
  const ImageFormat format = DetectImageFormat(encoded);
  HeaderInfo header;
  switch (format) {
    case ImageFormat::kPng: {
      ASSIGN_OR_RETURN(header, CheckPngStructure(encoded));
      break;
    }
    case ImageFormat::kJpeg: {
      ASSIGN_OR_RETURN(header, CheckJpegStructure(encoded));
      break;
    }
    case ImageFormat::kUnknown: {
      const size_t k = std::min<size_t>(encoded.size(), 8);
      std::string lead;
      for (size_t i = 0; i < k; ++i) {
        absl::StrAppendFormat(&lead, "%s%02X", i ? " " : "",
                              static_cast<unsigned char>(encoded[i]));
      }
      return absl::InvalidArgumentError(absl::StrFormat(
          "image data (%d bytes) is neither PNG nor JPEG: leading bytes %s "
          "(PNG starts 89 50 4E 47, JPEG starts FF D8 FF)",
          encoded.size(), lead));
    }
  }
  const std::string_view name = ImageFormatName(format);
  if (header.width <= 0 || header.height <= 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s header declares an empty image (%dx%d)", name, header.width, header.height));
  }
  if (header.bits_per_sample < 1 || header.bits_per_sample > 8) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s header declares %d-bit samples (%dx%d); only 8-bit images (or palette / grey "
        "images of fewer bits) are accepted",
        name, header.bits_per_sample, header.width, header.height));
  }
  const int64_t pixels = int64_t{header.width} * header.height;
  if (options.max_pixels > 0 && pixels > options.max_pixels) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s image is %dx%d = %d pixels, more than the limit of %d "
        "(DecodeOptions::max_pixels)",
        name, header.width, header.height, pixels, options.max_pixels));
  }

  cv::Mat decoded;
  try {
    const cv::Mat buffer(1, static_cast<int>(encoded.size()), CV_8UC1,
                         const_cast<char*>(encoded.data()));
    decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s data (%d bytes, %dx%d per header) could not be decoded: %s", name,
        encoded.size(), header.width, header.height, e.what()));
  }
  if (decoded.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s data (%d bytes, %dx%d per header) could not be decoded: the "
        "compressed image data is corrupt",
        name, encoded.size(), header.width, header.height));
  }

  if (decoded.depth() != CV_8U) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s image has unsupported sample type %s; expected 8-bit", name,
        cv::typeToString(decoded.type())));
  }

  const int channels = decoded.channels();
  if (channels != 3 && options.channel_policy == ChannelPolicy::kRejectNonRgb) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s image has %d channel(s) (%s); only 3-channel colour is accepted "
        "(ChannelPolicy::kRejectNonRgb)",
        name, channels, channels == 1 ? "grayscale" : channels == 4 ? "with alpha" : "other"));
  }
  cv::Mat rgb;
  switch (channels) {
    case 1:
      cv::cvtColor(decoded, rgb, cv::COLOR_GRAY2RGB);
      break;
    case 3:
      cv::cvtColor(decoded, rgb, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(decoded, rgb, cv::COLOR_BGRA2RGB);
      break;
    default:
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s image has %d channels; expected 1 (grayscale), 3 (colour) or 4 "
          "(colour + alpha)",
          name, channels));
  }
  return rgb;
}

absl::StatusOr<cv::Mat> FromRawRgb8(std::string_view pixels, int width, int height,
                                    int channels, int64_t max_pixels) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "raw image dimensions must be positive, got width=%d height=%d", width, height));
  }
  if (max_pixels > 0 && int64_t{width} * height > max_pixels) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "raw image is %dx%d = %d pixels, more than the limit of %d", width, height,
        int64_t{width} * height, max_pixels));
  }
  if (channels != 3) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "raw image must be interleaved RGB8 with channels=3, got channels=%d "
        "(convert grayscale/RGBA to RGB before sending)",
        channels));
  }
  if (pixels.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "raw image data is empty (0 bytes) for %dx%d RGB8", width, height));
  }
  const int64_t expected = int64_t{width} * height * channels;
  if (static_cast<int64_t>(pixels.size()) != expected) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "raw image has %d bytes but width*height*channels = %d*%d*%d = %d",
        pixels.size(), width, height, channels, expected));
  }
  cv::Mat rgb(height, width, CV_8UC3);
  std::copy(pixels.begin(), pixels.end(), reinterpret_cast<char*>(rgb.data));
  return rgb;
}

absl::Status ValidateRgb8(const cv::Mat& rgb, std::string_view what) {
  if (rgb.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s is empty", what));
  }
  if (rgb.type() != CV_8UC3 || rgb.dims != 2) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s must be a 2-D CV_8UC3 RGB image, got %s", what, MatDescription(rgb)));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> EncodeImage(const cv::Mat& rgb, const EncodeOptions& options) {
  RETURN_IF_ERROR(ValidateRgb8(rgb, "image to encode"));
  std::string extension;
  std::vector<int> params;
  switch (options.format) {
    case ImageFormat::kPng:
      if (options.png_compression < 0 || options.png_compression > 9) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "png_compression must be in [0, 9], got %d", options.png_compression));
      }
      extension = ".png";
      params = {cv::IMWRITE_PNG_COMPRESSION, options.png_compression};
      break;
    case ImageFormat::kJpeg:
      if (options.jpeg_quality < 0 || options.jpeg_quality > 100) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "jpeg_quality must be in [0, 100], got %d", options.jpeg_quality));
      }
      extension = ".jpg";
      params = {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality};
      break;
    case ImageFormat::kUnknown:
      return absl::InvalidArgumentError("EncodeImage: format must be kPng or kJpeg");
  }
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uchar> bytes;
  try {
    if (!cv::imencode(extension, bgr, bytes, params)) {
      return absl::InternalError(absl::StrFormat(
          "OpenCV could not encode a %dx%d image as %s", rgb.cols, rgb.rows,
          ImageFormatName(options.format)));
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrFormat(
        "OpenCV could not encode a %dx%d image as %s: %s", rgb.cols, rgb.rows,
        ImageFormatName(options.format), e.what()));
  }
  return std::string(bytes.begin(), bytes.end());
}

absl::StatusOr<CropRect> ComputeCenterCrop(int width, int height) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot centre-crop a %dx%d image: width and height must be positive", width,
        height));
  }
  CropRect crop;
  crop.side = std::min(width, height);
  crop.x = (width - crop.side) / 2;
  crop.y = (height - crop.side) / 2;
  return crop;
}

absl::StatusOr<cv::Mat> CenterCrop(const cv::Mat& rgb, CropRect* crop) {
  RETURN_IF_ERROR(ValidateRgb8(rgb, "image to crop"));
  ASSIGN_OR_RETURN(const CropRect rect, ComputeCenterCrop(rgb.cols, rgb.rows));
  if (crop != nullptr) *crop = rect;
  return rgb(cv::Rect(rect.x, rect.y, rect.side, rect.side)).clone();
}

absl::StatusOr<cv::Mat> ResizeSquare(const cv::Mat& rgb, int side) {
  RETURN_IF_ERROR(ValidateRgb8(rgb, "image to resize"));
  if (side <= 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("resize target side must be positive, got %d", side));
  }
  if (rgb.cols == side && rgb.rows == side) return rgb.clone();
  const bool shrinking = rgb.cols >= side && rgb.rows >= side;
  cv::Mat out;
  cv::resize(rgb, out, cv::Size(side, side), 0, 0,
             shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

absl::StatusOr<PreprocessedFrame> Preprocess(const cv::Mat& rgb,
                                             const PreprocessOptions& options) {
  RETURN_IF_ERROR(ValidateRgb8(rgb, "frame"));
  if (options.output_side <= 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "PreprocessOptions::output_side must be positive, got %d", options.output_side));
  }
  PreprocessedFrame frame;
  frame.source_size = rgb.size();
  ASSIGN_OR_RETURN(frame.crop, ComputeCenterCrop(rgb.cols, rgb.rows));
  // Resize straight from the ROI view: no intermediate copy of the crop.
  const cv::Mat square = rgb(cv::Rect(frame.crop.x, frame.crop.y, frame.crop.side, frame.crop.side));
  ASSIGN_OR_RETURN(frame.image, ResizeSquare(square, options.output_side));
  return frame;
}

}  // namespace concepttree::image
