#include "common/image/image.h"

#include <cstdint>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace concepttree::image {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

// A deterministic RGB test pattern with distinct values per channel.
cv::Mat Pattern(int width, int height) {
  cv::Mat rgb(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>((x * 7 + y) % 256),
                                          static_cast<uint8_t>((y * 5) % 256),
                                          static_cast<uint8_t>((x + y * 3) % 256));
    }
  }
  return rgb;
}

std::string ToString(const std::vector<uchar>& bytes) {
  return std::string(bytes.begin(), bytes.end());
}

// Encodes with OpenCV directly (BGR convention), bypassing the adapter.
std::string OpenCvEncode(const cv::Mat& mat, const std::string& ext) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(ext, mat, bytes));
  return ToString(bytes);
}

bool MatsEqual(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// ---------------------------------------------------------------- decoding

TEST(ImageDecode, PngRoundTripIsExact) {
  const cv::Mat rgb = Pattern(64, 48);
  absl::StatusOr<std::string> png = EncodeImage(rgb, {.format = ImageFormat::kPng});
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_EQ(DetectImageFormat(*png), ImageFormat::kPng);
  absl::StatusOr<cv::Mat> decoded = DecodeImage(*png);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_TRUE(MatsEqual(*decoded, rgb));
}

TEST(ImageDecode, JpegRoundTripIsClose) {
  cv::Mat rgb(64, 64, CV_8UC3);
  cv::GaussianBlur(Pattern(64, 64), rgb, cv::Size(5, 5), 2.0);  // JPEG-friendly content
  absl::StatusOr<std::string> jpeg =
      EncodeImage(rgb, {.format = ImageFormat::kJpeg, .jpeg_quality = 98});
  ASSERT_TRUE(jpeg.ok()) << jpeg.status();
  EXPECT_EQ(DetectImageFormat(*jpeg), ImageFormat::kJpeg);
  absl::StatusOr<cv::Mat> decoded = DecodeImage(*jpeg);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_EQ(decoded->size(), rgb.size());
  ASSERT_EQ(decoded->type(), CV_8UC3);
  EXPECT_LT(cv::norm(*decoded, rgb, cv::NORM_L1) / rgb.total() / 3, 3.0);
}

// The structure check must accept every valid JPEG variant, not just
// baseline: progressive scans, restart markers, optimised Huffman tables.
TEST(ImageDecode, JpegVariantsPassTheStructureCheck) {
  cv::Mat bgr;
  cv::GaussianBlur(Pattern(97, 61), bgr, cv::Size(3, 3), 1.0);
  const std::vector<std::vector<int>> variants = {
      {cv::IMWRITE_JPEG_PROGRESSIVE, 1},
      {cv::IMWRITE_JPEG_RST_INTERVAL, 1},
      {cv::IMWRITE_JPEG_OPTIMIZE, 1, cv::IMWRITE_JPEG_QUALITY, 30},
      {cv::IMWRITE_JPEG_LUMA_QUALITY, 60, cv::IMWRITE_JPEG_CHROMA_QUALITY, 20}};
  for (size_t v = 0; v < variants.size(); ++v) {
    std::vector<uchar> bytes;
    ASSERT_TRUE(cv::imencode(".jpg", bgr, bytes, variants[v]));
    absl::StatusOr<cv::Mat> decoded = DecodeImage(ToString(bytes));
    ASSERT_TRUE(decoded.ok()) << "variant " << v << ": " << decoded.status();
    EXPECT_EQ(decoded->size(), cv::Size(97, 61));
    // Trailing bytes after EOI (some cameras pad) are tolerated.
    absl::StatusOr<cv::Mat> padded = DecodeImage(ToString(bytes) + std::string(16, '\0'));
    EXPECT_TRUE(padded.ok()) << "variant " << v << ": " << padded.status();
  }
  // A one-component (grayscale) JPEG becomes R=G=B.
  std::vector<uchar> gray_jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", cv::Mat(16, 16, CV_8UC1, cv::Scalar(90)), gray_jpeg));
  absl::StatusOr<cv::Mat> gray = DecodeImage(ToString(gray_jpeg));
  ASSERT_TRUE(gray.ok()) << gray.status();
  const cv::Vec3b px = gray->at<cv::Vec3b>(8, 8);
  EXPECT_EQ(px[0], px[1]);
  EXPECT_EQ(px[1], px[2]);
  EXPECT_NEAR(px[0], 90, 2);
}

TEST(ImageDecode, RedStaysRedThroughPngWrittenFromRgbMat) {
  const cv::Mat red(8, 8, CV_8UC3, cv::Scalar(255, 0, 0));  // RGB: R=255
  absl::StatusOr<std::string> png = EncodeImage(red);
  ASSERT_TRUE(png.ok()) << png.status();
  absl::StatusOr<cv::Mat> decoded = DecodeImage(*png);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->at<cv::Vec3b>(3, 3), cv::Vec3b(255, 0, 0));

  // And the file really is red for any other reader: OpenCV's own decoder
  // (BGR convention) sees B=0, G=0, R=255.
  const cv::Mat bgr = cv::imdecode(cv::Mat(1, static_cast<int>(png->size()), CV_8UC1,
                                           const_cast<char*>(png->data())),
                                   cv::IMREAD_COLOR);
  EXPECT_EQ(bgr.at<cv::Vec3b>(3, 3), cv::Vec3b(0, 0, 255));
}

TEST(ImageDecode, BgrFileFromOpenCvDecodesToRgb) {
  const cv::Mat bgr_red(4, 4, CV_8UC3, cv::Scalar(0, 0, 255));  // BGR red
  absl::StatusOr<cv::Mat> decoded = DecodeImage(OpenCvEncode(bgr_red, ".png"));
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
}

TEST(ImageDecode, AcceptsVectorOfBytes) {
  std::vector<uchar> bytes;
  ASSERT_TRUE(cv::imencode(".png", Pattern(5, 5), bytes));
  absl::StatusOr<cv::Mat> decoded =
      DecodeImage(std::vector<uint8_t>(bytes.begin(), bytes.end()));
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->size(), cv::Size(5, 5));
}

TEST(ImageDecode, GrayscaleIsReplicatedByDefaultAndRejectedOnRequest) {
  cv::Mat gray(6, 10, CV_8UC1, cv::Scalar(77));
  const std::string png = OpenCvEncode(gray, ".png");
  absl::StatusOr<cv::Mat> rgb = DecodeImage(png);
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  ASSERT_EQ(rgb->type(), CV_8UC3);
  EXPECT_EQ(rgb->at<cv::Vec3b>(2, 2), cv::Vec3b(77, 77, 77));

  absl::StatusOr<cv::Mat> strict =
      DecodeImage(png, {.channel_policy = ChannelPolicy::kRejectNonRgb});
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(strict.status().message(), AllOf(HasSubstr("1 channel"), HasSubstr("grayscale")));
}

TEST(ImageDecode, AlphaIsDroppedByDefaultAndRejectedOnRequest) {
  // BGRA for OpenCV: blue=10, green=20, red=200, alpha=30 (mostly transparent).
  cv::Mat bgra(4, 4, CV_8UC4, cv::Scalar(10, 20, 200, 30));
  const std::string png = OpenCvEncode(bgra, ".png");
  absl::StatusOr<cv::Mat> rgb = DecodeImage(png);
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  EXPECT_EQ(rgb->at<cv::Vec3b>(1, 1), cv::Vec3b(200, 20, 10));  // not composited

  absl::StatusOr<cv::Mat> strict =
      DecodeImage(png, {.channel_policy = ChannelPolicy::kRejectNonRgb});
  ASSERT_FALSE(strict.ok());
  EXPECT_THAT(strict.status().message(), AllOf(HasSubstr("4 channel"), HasSubstr("alpha")));
}

TEST(ImageDecode, SixteenBitPngIsRefusedFromItsHeader) {
  cv::Mat bgr16(3, 3, CV_16UC3, cv::Scalar(0, 257 * 100, 65535));
  absl::StatusOr<cv::Mat> rgb = DecodeImage(OpenCvEncode(bgr16, ".png"));
  ASSERT_FALSE(rgb.ok());
  EXPECT_EQ(rgb.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(rgb.status().message(), AllOf(HasSubstr("16-bit samples"), HasSubstr("3x3"), HasSubstr("only 8-bit")));
}

// The bomb: a small PNG whose header declares 10000x10000 16-bit RGB. Refused from the
// header (its IDAT is never inflated), whichever of the two limits a caller relaxes.
TEST(ImageDecode, DeclaredBombIsRefusedBeforeDecoding) {
  std::string png = OpenCvEncode(cv::Mat(2, 2, CV_16UC3, cv::Scalar(1, 2, 3)), ".png");
  const auto put32 = [&](size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) png[at + k] = static_cast<char>((v >> (24 - 8 * k)) & 0xFF);
  };
  put32(16, 10000);  // IHDR width (signature 8 + length 4 + type 4)
  put32(20, 10000);  // IHDR height
  absl::StatusOr<cv::Mat> r = DecodeImage(png);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("16-bit samples (10000x10000)"));
  std::string eight = OpenCvEncode(cv::Mat(2, 2, CV_8UC3, cv::Scalar(1, 2, 3)), ".png");
  png.swap(eight);
  put32(16, 10000);
  put32(20, 10000);
  r = DecodeImage(png);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("10000x10000 = 100000000 pixels"), HasSubstr("4000000")));
}

TEST(ImageDecode, EmptyInputIsRejected) {
  absl::StatusOr<cv::Mat> r = DecodeImage(std::string_view());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("empty (0 bytes)"));
}

TEST(ImageDecode, UnknownFormatNamesTheLeadingBytes) {
  absl::StatusOr<cv::Mat> r = DecodeImage(std::string("GIF89a......"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(),
              AllOf(HasSubstr("neither PNG nor JPEG"), HasSubstr("47 49 46 38"),
                    HasSubstr("12 bytes")));

  // BMP decodes fine in OpenCV but is not an accepted wire format.
  EXPECT_FALSE(DecodeImage(OpenCvEncode(Pattern(4, 4), ".bmp")).ok());
}

TEST(ImageDecode, TruncatedPngIsRejected) {
  const std::string png = *EncodeImage(Pattern(64, 64));
  for (size_t keep : {size_t{4}, size_t{20}, png.size() / 2, png.size() - 1}) {
    absl::StatusOr<cv::Mat> r = DecodeImage(std::string_view(png).substr(0, keep));
    ASSERT_FALSE(r.ok()) << "kept " << keep << " of " << png.size() << " bytes";
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    if (keep >= 8) {
      EXPECT_THAT(r.status().message(), AllOf(HasSubstr("PNG"), HasSubstr("truncated")))
          << "kept " << keep;
    }
  }
}

TEST(ImageDecode, TruncatedJpegIsRejected) {
  const std::string jpeg = *EncodeImage(Pattern(64, 64), {.format = ImageFormat::kJpeg});
  for (size_t keep : {size_t{3}, size_t{10}, jpeg.size() / 2, jpeg.size() - 2}) {
    absl::StatusOr<cv::Mat> r = DecodeImage(std::string_view(jpeg).substr(0, keep));
    ASSERT_FALSE(r.ok()) << "kept " << keep << " of " << jpeg.size() << " bytes";
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), AllOf(HasSubstr("JPEG"), HasSubstr("truncated")))
        << "kept " << keep;
  }
}

TEST(ImageDecode, CorruptPngDataIsRejected) {
  std::string png = *EncodeImage(Pattern(64, 64));
  // Damage the compressed pixel data but keep the chunk structure: the CRC
  // check or the inflater fails.
  const size_t idat = png.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  for (size_t i = idat + 8; i < idat + 40; ++i) png[i] = static_cast<char>(png[i] ^ 0x5A);
  absl::StatusOr<cv::Mat> r = DecodeImage(png);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("png"), HasSubstr("could not be decoded")));
}

TEST(ImageDecode, CorruptPngHeaderIsRejected) {
  std::string png = *EncodeImage(Pattern(8, 8));
  png[12] = 'X';  // first chunk type IHDR -> XHDR
  absl::StatusOr<cv::Mat> r = DecodeImage(png);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("corrupt"), HasSubstr("IHDR")));
}

TEST(ImageDecode, CorruptJpegStructureIsRejected) {
  std::string jpeg = *EncodeImage(Pattern(16, 16), {.format = ImageFormat::kJpeg});
  // Overwrite the 0xFF of the marker that follows the first segment (APP0).
  const uint32_t app0_len = (static_cast<uint8_t>(jpeg[4]) << 8) | static_cast<uint8_t>(jpeg[5]);
  jpeg[4 + app0_len] = 0x42;
  absl::StatusOr<cv::Mat> r = DecodeImage(jpeg);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(),
              AllOf(HasSubstr("corrupt"), HasSubstr("expected a marker"), HasSubstr("0x42")));
}

TEST(ImageDecode, OversizedImageIsRejectedBeforeDecoding) {
  const std::string png = *EncodeImage(Pattern(40, 30));
  absl::StatusOr<cv::Mat> r = DecodeImage(png, {.max_pixels = 1000});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("40x30"), HasSubstr("1200"), HasSubstr("1000")));
  EXPECT_TRUE(DecodeImage(png, {.max_pixels = 1200}).ok());
  EXPECT_EQ(DecodeOptions{}.max_pixels, 4000000);
  EXPECT_THAT(FromRawRgb8(std::string(1200 * 3, '\0'), 40, 30, 3, 1000).status().message(),
              HasSubstr("40x30 = 1200 pixels, more than the limit of 1000"));
  EXPECT_TRUE(FromRawRgb8(std::string(1200 * 3, '\0'), 40, 30, 3, 1200).ok());
}

// ---------------------------------------------------------------- raw pixels

TEST(ImageRaw, WrapsInterleavedRgb) {
  std::string pixels = {10, 20, 30, 40, 50, 60};  // 2x1: (10,20,30) (40,50,60)
  absl::StatusOr<cv::Mat> rgb = FromRawRgb8(pixels, 2, 1, 3);
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  EXPECT_EQ(rgb->type(), CV_8UC3);
  EXPECT_EQ(rgb->at<cv::Vec3b>(0, 1), cv::Vec3b(40, 50, 60));
  pixels[0] = 99;  // the mat owns a copy
  EXPECT_EQ(rgb->at<cv::Vec3b>(0, 0)[0], 10);
}

TEST(ImageRaw, WrongByteCountNamesAllValues) {
  absl::StatusOr<cv::Mat> r = FromRawRgb8(std::string(100, '\0'), 640, 480, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(),
              AllOf(HasSubstr("100 bytes"), HasSubstr("640*480*3"), HasSubstr("921600")));
}

TEST(ImageRaw, WrongChannelCountIsRejected) {
  absl::StatusOr<cv::Mat> r = FromRawRgb8(std::string(16, '\0'), 2, 2, 4);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("channels=4"));
  r = FromRawRgb8(std::string(4, '\0'), 2, 2, 1);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("channels=1"));
}

TEST(ImageRaw, NonPositiveDimensionsAndEmptyDataAreRejected) {
  absl::StatusOr<cv::Mat> r = FromRawRgb8(std::string(3, '\0'), 0, 1, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("width=0"), HasSubstr("height=1")));
  r = FromRawRgb8(std::string_view(), 4, 4, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("empty"), HasSubstr("4x4")));
}

// ---------------------------------------------------------------- encoding

TEST(ImageEncode, RejectsNonRgbMatsAndBadOptions) {
  absl::StatusOr<std::string> r = EncodeImage(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)));
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("CV_8UC3"), HasSubstr("CV_8UC1")));
  EXPECT_FALSE(EncodeImage(cv::Mat()).ok());
  r = EncodeImage(Pattern(4, 4), {.format = ImageFormat::kJpeg, .jpeg_quality = 101});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("101"));
  EXPECT_FALSE(EncodeImage(Pattern(4, 4), {.format = ImageFormat::kUnknown}).ok());
}

TEST(ImageValidate, DescribesWrongType) {
  absl::Status s = ValidateRgb8(cv::Mat(3, 5, CV_32FC3), "frame");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), AllOf(HasSubstr("frame"), HasSubstr("CV_32FC3"), HasSubstr("5x3")));
  EXPECT_TRUE(ValidateRgb8(Pattern(2, 2)).ok());
}

// ---------------------------------------------------------------- geometry

TEST(ImageGeometry, CenterCropOfCameraFrame) {
  absl::StatusOr<CropRect> c = ComputeCenterCrop(1280, 720);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(*c, (CropRect{.x = 280, .y = 0, .side = 720}));
}

TEST(ImageGeometry, CenterCropOfPortraitAndOddSizes) {
  EXPECT_EQ(*ComputeCenterCrop(720, 1280), (CropRect{.x = 0, .y = 280, .side = 720}));
  EXPECT_EQ(*ComputeCenterCrop(300, 300), (CropRect{.x = 0, .y = 0, .side = 300}));
  EXPECT_EQ(*ComputeCenterCrop(101, 100), (CropRect{.x = 0, .y = 0, .side = 100}));
  EXPECT_EQ(*ComputeCenterCrop(103, 100), (CropRect{.x = 1, .y = 0, .side = 100}));
  absl::StatusOr<CropRect> bad = ComputeCenterCrop(0, 720);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("0x720"));
}

// 1280x720 frame: blue left margin, green right margin, red centre square
// with a white 72x72 marker whose top-left is at (280+360, 360).
cv::Mat LandscapeFrame() {
  cv::Mat rgb(720, 1280, CV_8UC3, cv::Scalar(255, 0, 0));
  rgb(cv::Rect(0, 0, 280, 720)).setTo(cv::Scalar(0, 0, 255));
  rgb(cv::Rect(1000, 0, 280, 720)).setTo(cv::Scalar(0, 255, 0));
  rgb(cv::Rect(280 + 360, 360, 72, 72)).setTo(cv::Scalar(255, 255, 255));
  return rgb;
}

TEST(ImageGeometry, PreprocessLandscapeKeepsOnlyTheCentreSquare) {
  absl::StatusOr<PreprocessedFrame> f = Preprocess(LandscapeFrame());
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->crop, (CropRect{.x = 280, .y = 0, .side = 720}));
  EXPECT_EQ(f->source_size, cv::Size(1280, 720));
  ASSERT_EQ(f->image.size(), cv::Size(kFrameSide, kFrameSide));
  ASSERT_EQ(f->image.type(), CV_8UC3);
  EXPECT_TRUE(f->image.isContinuous());
  // No margin colour leaks in: blue/green appear only inside the white marker.
  cv::Mat channels[3];
  cv::split(f->image, channels);
  cv::Mat outside_marker(kFrameSide, kFrameSide, CV_8UC1, cv::Scalar(255));
  // Marker maps to [128, 153.6) in both axes (360/720*256, 432/720*256).
  outside_marker(cv::Rect(127, 127, 29, 29)).setTo(0);
  double max_g = 0, max_b = 0, min_r = 0;
  cv::minMaxLoc(channels[1], nullptr, &max_g, nullptr, nullptr, outside_marker);
  cv::minMaxLoc(channels[2], nullptr, &max_b, nullptr, nullptr, outside_marker);
  cv::minMaxLoc(channels[0], &min_r, nullptr, nullptr, nullptr);
  EXPECT_EQ(max_g, 0);
  EXPECT_EQ(max_b, 0);
  EXPECT_EQ(min_r, 255);
  // The marker lands where the geometry says.
  EXPECT_EQ(f->image.at<cv::Vec3b>(140, 140), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(f->image.at<cv::Vec3b>(120, 140), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(f->image.at<cv::Vec3b>(160, 140), cv::Vec3b(255, 0, 0));
}

TEST(ImageGeometry, PreprocessPortraitCropsVertically) {
  cv::Mat rgb(1280, 720, CV_8UC3, cv::Scalar(0, 255, 0));
  rgb(cv::Rect(0, 280, 720, 720)).setTo(cv::Scalar(255, 0, 0));
  absl::StatusOr<PreprocessedFrame> f = Preprocess(rgb);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->crop, (CropRect{.x = 0, .y = 280, .side = 720}));
  EXPECT_EQ(cv::norm(f->image, cv::Mat(256, 256, CV_8UC3, cv::Scalar(255, 0, 0)), cv::NORM_INF), 0);
}

TEST(ImageGeometry, PreprocessUpscalesSmallFramesAndHonoursOutputSide) {
  absl::StatusOr<PreprocessedFrame> f = Preprocess(Pattern(100, 50));
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->crop, (CropRect{.x = 25, .y = 0, .side = 50}));
  EXPECT_EQ(f->image.size(), cv::Size(256, 256));
  f = Preprocess(Pattern(64, 64), {.output_side = 32});
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->image.size(), cv::Size(32, 32));
  EXPECT_FALSE(Preprocess(Pattern(64, 64), {.output_side = 0}).ok());
  EXPECT_FALSE(Preprocess(cv::Mat()).ok());
}

TEST(ImageGeometry, ResizeShrinksWithAreaAveraging) {
  // A 2x2-pixel checkerboard shrunk by 2 with INTER_AREA is uniform grey;
  // nearest or linear sampling would keep (some of) the pattern.
  cv::Mat board(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      board.at<cv::Vec3b>(y, x) = ((x + y) % 2) ? cv::Vec3b(200, 200, 200) : cv::Vec3b(0, 0, 0);
  absl::StatusOr<cv::Mat> small = ResizeSquare(board, 128);
  ASSERT_TRUE(small.ok());
  double lo = 0, hi = 0;
  cv::minMaxLoc(small->reshape(1), &lo, &hi);
  EXPECT_EQ(lo, 100);
  EXPECT_EQ(hi, 100);
}

TEST(ImageGeometry, CenterCropReturnsOwnedSquare) {
  CropRect rect;
  absl::StatusOr<cv::Mat> sq = CenterCrop(LandscapeFrame(), &rect);
  ASSERT_TRUE(sq.ok());
  EXPECT_EQ(rect, (CropRect{.x = 280, .y = 0, .side = 720}));
  EXPECT_EQ(sq->size(), cv::Size(720, 720));
  EXPECT_TRUE(sq->isContinuous());
  EXPECT_EQ(sq->at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
}

}  // namespace
}  // namespace concepttree::image
