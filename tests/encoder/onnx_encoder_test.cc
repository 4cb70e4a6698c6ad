#include "common/encoder/onnx_encoder.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/encoder/scenes.h"
#include "tests/encoder/test_models.h"
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

namespace concepttree::encoder {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr int kSide = 32;
constexpr float kMean[3] = {0.485f, 0.456f, 0.406f};
constexpr float kStd[3] = {0.229f, 0.224f, 0.225f};

cv::Mat Pattern(int side, int phase) {
  cv::Mat rgb(side, side, CV_8UC3);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      rgb.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uint8_t>((x * 9 + y * 2 + phase * 31) % 256),
                    static_cast<uint8_t>((y * 7 + phase * 17) % 256),
                    static_cast<uint8_t>(((x * y) / 3 + phase * 5) % 256));
    }
  }
  return rgb;
}

// Independent reference for tiny_conv: ImageNet-normalised NCHW input, 3x3
// zero-padded convolution with the known weights, then the spatial mean.
// Returns conv[o][y][x] and fills `pooled`.
std::vector<double> ReferenceConv(const cv::Mat& rgb, std::vector<double>* pooled) {
  const int s = rgb.rows;
  auto input = [&](int c, int y, int x) -> double {
    if (y < 0 || x < 0 || y >= s || x >= s) return 0.0;
    return (rgb.at<cv::Vec3b>(y, x)[c] / 255.0 - kMean[c]) / kStd[c];
  };
  std::vector<double> conv(4 * s * s, 0.0);
  pooled->assign(4, 0.0);
  for (int o = 0; o < 4; ++o) {
    for (int y = 0; y < s; ++y) {
      for (int x = 0; x < s; ++x) {
        double acc = testing_models::TinyConvBias(o);
        for (int c = 0; c < 3; ++c)
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
              acc += testing_models::TinyConvWeight(o, c, i, j) * input(c, y + i - 1, x + j - 1);
        conv[(o * s + y) * s + x] = acc;
        (*pooled)[o] += acc / (s * s);
      }
    }
  }
  return conv;
}

class OnnxEncoderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<std::string> path = testing_models::Make("tiny_conv");
    ASSERT_TRUE(path.ok()) << path.status();
    tiny_path_ = new std::string(*path);
  }
  static void TearDownTestSuite() {
    delete tiny_path_;
    tiny_path_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(tiny_path_, nullptr) << "test model was not generated"; }

  EncoderSpec TinySpec() const {
    EncoderSpec spec;
    spec.kind = "onnx";
    spec.model_path = *tiny_path_;
    spec.input_size = kSide;
    spec.output_layer = std::string(kNetworkOutput);
    return spec;
  }

  std::unique_ptr<OnnxEncoder> CreateOrDie(const EncoderSpec& spec) {
    absl::StatusOr<std::unique_ptr<OnnxEncoder>> enc = OnnxEncoder::Create(spec);
    EXPECT_TRUE(enc.ok()) << enc.status();
    return enc.ok() ? std::move(*enc) : nullptr;
  }

  static std::string* tiny_path_;
};
std::string* OnnxEncoderTest::tiny_path_ = nullptr;

// The tiny model's conv layer as OpenCV 4.6 names it (node "conv1").
constexpr char kConvLayer[] = "onnx_node!conv1";

TEST_F(OnnxEncoderTest, NetworkOutputMatchesIndependentReference) {
  auto enc = CreateOrDie(TinySpec());
  ASSERT_NE(enc, nullptr);
  EXPECT_EQ(enc->dim(), 4);
  EXPECT_EQ(enc->id(), "onnx:tiny_conv");
  for (int phase : {0, 1, 2}) {
    const cv::Mat img = Pattern(kSide, phase);
    std::vector<double> want;
    ReferenceConv(img, &want);
    absl::StatusOr<FeatureVector> got = enc->Encode(img);
    ASSERT_TRUE(got.ok()) << got.status();
    ASSERT_EQ(got->values.size(), 4u);
    for (int o = 0; o < 4; ++o) EXPECT_NEAR(got->values[o], want[o], 1e-4) << "o=" << o;
    EXPECT_EQ(got->encoder_id, enc->id());
    EXPECT_EQ(got->encoder_version, enc->version());
  }
}

TEST_F(OnnxEncoderTest, FourDimensionalLayerIsPooledOrFlattened) {
  const cv::Mat img = Pattern(kSide, 4);
  std::vector<double> pooled;
  const std::vector<double> conv = ReferenceConv(img, &pooled);

  EncoderSpec spec = TinySpec();
  spec.output_layer = kConvLayer;
  spec.pooling = EncoderSpec::Pooling::kGlobal;
  auto gap = CreateOrDie(spec);
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->dim(), 4);
  absl::StatusOr<FeatureVector> g = gap->Encode(img);
  ASSERT_TRUE(g.ok()) << g.status();
  for (int o = 0; o < 4; ++o) EXPECT_NEAR(g->values[o], pooled[o], 1e-4);

  spec.pooling = EncoderSpec::Pooling::kFlatten;
  auto flat = CreateOrDie(spec);
  ASSERT_NE(flat, nullptr);
  EXPECT_EQ(flat->dim(), 4 * kSide * kSide);
  absl::StatusOr<FeatureVector> f = flat->Encode(img);
  ASSERT_TRUE(f.ok()) << f.status();
  ASSERT_EQ(f->values.size(), conv.size());
  double max_err = 0;
  for (size_t k = 0; k < conv.size(); ++k) max_err = std::max(max_err, std::abs(f->values[k] - conv[k]));
  EXPECT_LT(max_err, 1e-4);
}

TEST_F(OnnxEncoderTest, DefaultIsThePyramidOfTheLastFeatureMap) {
  const cv::Mat img = Pattern(kSide, 5);
  std::vector<double> pooled;
  const std::vector<double> conv = ReferenceConv(img, &pooled);
  EncoderSpec spec = TinySpec();
  spec.output_layer.clear();  // the last 4-D map: the conv layer
  auto enc = CreateOrDie(spec);
  ASSERT_NE(enc, nullptr);
  EXPECT_EQ(enc->output_layer(), kConvLayer);
  ASSERT_EQ(enc->dim(), 14 * 4);
  EXPECT_THAT(enc->version(), AllOf(HasSubstr("pool=pyramid"), HasSubstr(kConvLayer)));
  absl::StatusOr<FeatureVector> got = enc->Encode(img);
  ASSERT_TRUE(got.ok()) << got.status();
  // Independent pooling of the reference map: whole map, 2x2 cells, 3x3 cells (integer cell
  // bounds c*S/g), channel means, part after part.
  std::vector<double> want;
  for (int g = 1; g <= 3; ++g)
    for (int gy = 0; gy < g; ++gy)
      for (int gx = 0; gx < g; ++gx)
        for (int o = 0; o < 4; ++o) {
          double sum = 0;
          int count = 0;
          for (int y = gy * kSide / g; y < (gy + 1) * kSide / g; ++y)
            for (int x = gx * kSide / g; x < (gx + 1) * kSide / g; ++x, ++count) sum += conv[(o * kSide + y) * kSide + x];
          want.push_back(sum / count);
        }
  ASSERT_EQ(want.size(), got->values.size());
  for (size_t k = 0; k < want.size(); ++k) EXPECT_NEAR(got->values[k], want[k], 1e-4) << k;
  for (int o = 0; o < 4; ++o) EXPECT_NEAR(got->values[o], pooled[o], 1e-4);
}

TEST_F(OnnxEncoderTest, ExtraInputSizesAppendEachScalesFeatures) {
  EncoderSpec one = TinySpec();
  one.output_layer = kConvLayer;
  one.pooling = EncoderSpec::Pooling::kGlobal;
  EncoderSpec twice = one;
  twice.input_size = 2 * kSide;
  EncoderSpec both = one;
  both.extra_input_sizes = {2 * kSide};
  auto coarse = CreateOrDie(one);
  auto fine = CreateOrDie(twice);
  auto multi = CreateOrDie(both);
  ASSERT_NE(coarse, nullptr);
  ASSERT_NE(fine, nullptr);
  ASSERT_NE(multi, nullptr);
  EXPECT_EQ(multi->dim(), coarse->dim() + fine->dim());
  EXPECT_THAT(multi->version(), HasSubstr(absl::StrCat("input=", kSide, "+", 2 * kSide, ";")));
  EXPECT_THAT(coarse->version(), HasSubstr(absl::StrCat("input=", kSide, ";")));
  const cv::Mat img = Pattern(96, 7);
  const std::vector<float> a = coarse->Encode(img).value().values;
  const std::vector<float> b = fine->Encode(img).value().values;
  const std::vector<float> ab = multi->Encode(img).value().values;
  ASSERT_EQ(ab.size(), a.size() + b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(ab[k], a[k], 1e-6) << k;
  for (size_t k = 0; k < b.size(); ++k) EXPECT_NEAR(ab[a.size() + k], b[k], 1e-6) << k;
  const std::vector<FeatureVector> batch = multi->EncodeBatch({img, img}).value();
  ASSERT_EQ(batch.size(), 2u);
  EXPECT_EQ(batch[1].values, ab);

  both.extra_input_sizes = {2 * kSide, 5000};
  EXPECT_THAT(OnnxEncoder::Create(both).status().message(), HasSubstr("extra_input_sizes must each be in [8, 4096], got 5000"));
  EncoderSpec classic;
  classic.extra_input_sizes = {448};
  EXPECT_THAT(CreateEncoder(classic).status().message(), HasSubstr("classic encoder reads one scale"));
}

TEST_F(OnnxEncoderTest, L2NormalisationKeepsDirection) {
  EncoderSpec spec = TinySpec();
  auto raw = CreateOrDie(spec);
  spec.l2_normalize = true;
  auto unit = CreateOrDie(spec);
  ASSERT_NE(raw, nullptr);
  ASSERT_NE(unit, nullptr);
  const cv::Mat img = Pattern(kSide, 5);
  const std::vector<float> a = raw->Encode(img).value().values;
  const std::vector<float> b = unit->Encode(img).value().values;
  double norm = 0;
  for (float v : b) norm += v * v;
  EXPECT_NEAR(std::sqrt(norm), 1.0, 1e-5);
  EXPECT_NEAR(testing_scenes::Cosine(a, b), 1.0, 1e-6);
  EXPECT_NE(raw->version(), unit->version());
}

TEST_F(OnnxEncoderTest, ResizesInputToInputSize) {
  auto enc = CreateOrDie(TinySpec());
  ASSERT_NE(enc, nullptr);
  const cv::Mat big = Pattern(96, 6);
  cv::Mat small;
  cv::resize(big, small, cv::Size(kSide, kSide), 0, 0, cv::INTER_AREA);
  std::vector<double> want;
  ReferenceConv(small, &want);
  absl::StatusOr<FeatureVector> got = enc->Encode(big);
  ASSERT_TRUE(got.ok()) << got.status();
  for (int o = 0; o < 4; ++o) EXPECT_NEAR(got->values[o], want[o], 1e-4);
}

TEST_F(OnnxEncoderTest, BatchEqualsSingle) {
  std::vector<cv::Mat> images;
  for (int k = 0; k < 5; ++k) images.push_back(Pattern(kSide, 10 + k));
  for (int max_batch : {1, 3, 8}) {
    EncoderSpec spec = TinySpec();
    spec.max_batch = max_batch;
    auto enc = CreateOrDie(spec);
    ASSERT_NE(enc, nullptr);
    absl::StatusOr<std::vector<FeatureVector>> batch = enc->EncodeBatch(images);
    ASSERT_TRUE(batch.ok()) << batch.status();
    ASSERT_EQ(batch->size(), images.size());
    for (size_t i = 0; i < images.size(); ++i) {
      const std::vector<float> single = enc->Encode(images[i]).value().values;
      for (int o = 0; o < 4; ++o) {
        EXPECT_NEAR((*batch)[i].values[o], single[o], 1e-5) << "max_batch " << max_batch;
      }
    }
  }
}

TEST_F(OnnxEncoderTest, ConcurrentEncodeMatchesSequential) {
  auto enc = CreateOrDie(TinySpec());
  ASSERT_NE(enc, nullptr);
  std::vector<cv::Mat> images;
  std::vector<std::vector<float>> want;
  for (int k = 0; k < 4; ++k) {
    images.push_back(Pattern(kSide, 20 + k));
    want.push_back(enc->Encode(images.back()).value().values);
  }
  std::vector<std::vector<float>> got(images.size());
  std::vector<std::thread> threads;
  for (size_t t = 0; t < images.size(); ++t) {
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 20; ++rep) got[t] = enc->Encode(images[t]).value().values;
    });
  }
  for (std::thread& th : threads) th.join();
  for (size_t t = 0; t < images.size(); ++t) EXPECT_EQ(got[t], want[t]) << "thread " << t;
}

TEST_F(OnnxEncoderTest, VersionTracksEverythingThatChangesFeatures) {
  EncoderSpec spec = TinySpec();
  const std::string base = CreateOrDie(spec)->version();
  EXPECT_EQ(CreateOrDie(spec)->version(), base);  // stable
  EXPECT_THAT(base, AllOf(HasSubstr("model=fnv1a64:"), HasSubstr("input=32")));
  EncoderSpec other = spec;
  other.input_size = 48;
  EXPECT_NE(CreateOrDie(other)->version(), base);
  other = spec;
  other.output_layer = kConvLayer;
  EXPECT_NE(CreateOrDie(other)->version(), base);
  other = spec;
  other.mean[1] = 0.5f;
  EXPECT_NE(CreateOrDie(other)->version(), base);
  other = spec;
  other.id = "onnx:my-model";
  EXPECT_EQ(CreateOrDie(other)->id(), "onnx:my-model");
}

TEST_F(OnnxEncoderTest, ModelBytesChangeTheVersion) {
  // A byte-for-byte copy has the same version; a changed file does not.
  const std::string copy = testing_models::OutputDir() + "/tiny_conv_copy." +
                           std::to_string(::getpid()) + ".onnx";
  std::filesystem::copy_file(*tiny_path_, copy, std::filesystem::copy_options::overwrite_existing);
  EncoderSpec spec = TinySpec();
  const std::string v1 = CreateOrDie(spec)->version();
  spec.model_path = copy;
  EXPECT_EQ(CreateOrDie(spec)->version(), v1);
  {
    // Append an unknown protobuf field (number 15, varint 1): the parser skips
    // it, so the model still loads, but the bytes differ.
    std::ofstream f(copy, std::ios::binary | std::ios::app);
    f.put(static_cast<char>(0x78));
    f.put(static_cast<char>(0x01));
  }
  auto changed = OnnxEncoder::Create(spec);
  ASSERT_TRUE(changed.ok()) << changed.status();
  EXPECT_NE((*changed)->version(), v1);
  std::filesystem::remove(copy);
}

TEST_F(OnnxEncoderTest, RejectsInvalidImages) {
  auto enc = CreateOrDie(TinySpec());
  ASSERT_NE(enc, nullptr);
  absl::StatusOr<FeatureVector> r = enc->Encode(cv::Mat(8, 8, CV_8UC1));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("onnx encoder input"), HasSubstr("CV_8UC1")));
  absl::StatusOr<std::vector<FeatureVector>> b =
      enc->EncodeBatch({Pattern(kSide, 0), cv::Mat()});
  ASSERT_FALSE(b.ok());
  EXPECT_THAT(b.status().message(), HasSubstr("image 1 of 2"));
}

TEST_F(OnnxEncoderTest, MissingFileIsNotFound) {
  EncoderSpec spec = TinySpec();
  spec.model_path = "/nonexistent/dir/resnet18_features.onnx";
  auto r = OnnxEncoder::Create(spec);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(r.status().message(), HasSubstr("/nonexistent/dir/resnet18_features.onnx"));
  spec.model_path = "";
  r = OnnxEncoder::Create(spec);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("model_path is empty"));
}

TEST_F(OnnxEncoderTest, UnloadableModelIsInvalidArgument) {
  const std::string garbage =
      testing_models::OutputDir() + "/garbage." + std::to_string(::getpid()) + ".onnx";
  {
    std::ofstream f(garbage, std::ios::binary);
    f << "this is not a protobuf \x01\x02\x03 model";
  }
  EncoderSpec spec = TinySpec();
  spec.model_path = garbage;
  auto r = OnnxEncoder::Create(spec);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), AllOf(HasSubstr("could not load ONNX model"), HasSubstr(garbage)));
  std::ofstream(garbage, std::ios::trunc).close();  // now empty
  r = OnnxEncoder::Create(spec);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("empty"));
  std::filesystem::remove(garbage);
}

TEST_F(OnnxEncoderTest, UnknownOutputLayerListsLayers) {
  EncoderSpec spec = TinySpec();
  spec.output_layer = "onnx_node!Reshape_103";
  auto r = OnnxEncoder::Create(spec);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(),
              AllOf(HasSubstr("'onnx_node!Reshape_103' not found"), HasSubstr(kConvLayer)));
}

TEST_F(OnnxEncoderTest, RejectsBadOptions) {
  EncoderSpec spec = TinySpec();
  spec.input_size = 3;
  EXPECT_THAT(OnnxEncoder::Create(spec).status().message(), HasSubstr("got 3"));
  spec = TinySpec();
  spec.max_batch = 0;
  EXPECT_THAT(OnnxEncoder::Create(spec).status().message(), HasSubstr("max_batch"));
  spec = TinySpec();
  spec.stddev[2] = 0.0f;
  EXPECT_THAT(OnnxEncoder::Create(spec).status().message(), HasSubstr("channel 2"));
}

// scripts/export_resnet18.py folds Identity nodes on initialisers because
// OpenCV 4.6 cannot import them; the folded model must load and compute the
// same function as the model without the Identity.
TEST_F(OnnxEncoderTest, FoldedIdentityModelLoadsInOpenCv) {
  absl::StatusOr<std::string> folded = testing_models::Make("identity");
  ASSERT_TRUE(folded.ok()) << folded.status();
  EncoderSpec spec = TinySpec();
  spec.model_path = *folded;
  auto enc = CreateOrDie(spec);
  ASSERT_NE(enc, nullptr);
  const cv::Mat img = Pattern(kSide, 8);
  std::vector<double> want;
  ReferenceConv(img, &want);
  const std::vector<float> got = enc->Encode(img).value().values;
  ASSERT_EQ(got.size(), 4u);
  for (int o = 0; o < 4; ++o) EXPECT_NEAR(got[o], want[o], 1e-4);

  spec.model_path = testing_models::UnfoldedIdentityPath();
  auto unfolded = OnnxEncoder::Create(spec);
  std::printf("OpenCV %s on the unfolded Identity model: %s\n", CV_VERSION,
              unfolded.ok() ? "loads" : std::string(unfolded.status().message()).c_str());
}

// The one real ImageNet CNN available to tests (see shared/models/README.md).
// In OpenCV 4.6 its 'onnx_node!Reshape_103' (the 1280-d penultimate layer)
// yields int8 codes; their scale is y_scale of GlobalAveragePool_97_quant in
// the file (tensor 464_scale = 0.019110054, uint8 zero point 0 -> int8 -128).
// The float feature map 'onnx_node!627_DequantizeLinear' pooled by the
// encoder must agree with the dequantised codes to within quantisation error.
constexpr float kMobileNetReshapeScale = 0.019110054f;
constexpr int kMobileNetReshapeZeroPoint = -128;

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(OnnxEncoderTest, RealMobileNetV2Int8Features) {
  const std::string path = testing_models::SharedDir() + "/models/mobilenetv2-12-int8.onnx";
  if (!std::filesystem::exists(path)) {
    GTEST_SKIP() << "no pretrained model at '" << path
                 << "' (CT_SHARED_DIR/models is absent in a fresh clone)";
  }
  EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = path;
  // The model's nominal side: the int8 pooled codes agree with the float map to within one
  // quantisation step there (at 448 the quantised average drifts further, 0.074).
  spec.input_size = 224;
  spec.output_layer = "onnx_node!Reshape_103";

  // Without a scale the int8 codes are refused, with a pointer to a float layer.
  absl::StatusOr<std::unique_ptr<OnnxEncoder>> refused = OnnxEncoder::Create(spec);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(refused.status().message(),
              AllOf(HasSubstr("int8"), HasSubstr("int8_output_scale"),
                    HasSubstr("'onnx_node!627_DequantizeLinear'")));

  spec.int8_output_scale = kMobileNetReshapeScale;
  spec.int8_output_zero_point = kMobileNetReshapeZeroPoint;
  auto enc = CreateOrDie(spec);
  ASSERT_NE(enc, nullptr);
  EXPECT_EQ(enc->dim(), 1280);
  EXPECT_EQ(enc->input_size(), 224);
  EXPECT_EQ(enc->id(), "onnx:mobilenetv2-12-int8");

  EncoderSpec float_spec = spec;
  float_spec.output_layer = "onnx_node!627_DequantizeLinear";
  float_spec.int8_output_scale = 0.0f;
  float_spec.pooling = EncoderSpec::Pooling::kGlobal;
  auto float_enc = CreateOrDie(float_spec);
  ASSERT_NE(float_enc, nullptr);
  EXPECT_EQ(float_enc->dim(), 1280);

  const cv::Mat kitchen = testing_scenes::RenderPreprocessed({.noise_seed = 3});
  cv::Mat stripes(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      stripes.at<cv::Vec3b>(y, x) = ((x / 16) % 2) ? cv::Vec3b(20, 40, 230) : cv::Vec3b(250, 240, 10);

  auto t0 = std::chrono::steady_clock::now();
  const std::vector<float> a = enc->Encode(kitchen).value().values;
  auto t1 = std::chrono::steady_clock::now();
  const std::vector<float> a2 = enc->Encode(kitchen).value().values;
  const std::vector<float> b = enc->Encode(stripes).value().values;
  ASSERT_EQ(a.size(), 1280u);
  ASSERT_EQ(b.size(), 1280u);
  double max_a = 0;
  for (float v : a) {
    ASSERT_TRUE(std::isfinite(v));
    ASSERT_GE(v, 0.0f);  // average of ReLU6 activations
    max_a = std::max(max_a, static_cast<double>(v));
  }
  for (float v : b) ASSERT_TRUE(std::isfinite(v));
  EXPECT_GT(max_a, 0.1);
  EXPECT_LE(max_a, 6.0 + 1e-4);
  EXPECT_EQ(a, a2);  // deterministic
  const double cosine = testing_scenes::Cosine(a, b);
  const double relative = testing_scenes::Distance(a, b) /
                          std::sqrt(testing_scenes::Distance(a, std::vector<float>(a.size(), 0.0f)) *
                                    testing_scenes::Distance(b, std::vector<float>(b.size(), 0.0f)));
  std::printf("mobilenetv2 int8: %.1f ms per frame; kitchen vs stripes: cosine %.3f, relative "
              "distance %.3f\n",
              std::chrono::duration<double, std::milli>(t1 - t0).count(), cosine, relative);
  EXPECT_LT(cosine, 0.8);
  EXPECT_GT(relative, 0.5);

  // Float feature map + pooling agrees with the dequantised int8 codes.
  const std::vector<float> f = float_enc->Encode(kitchen).value().values;
  double max_diff = 0;
  for (size_t k = 0; k < f.size(); ++k) max_diff = std::max(max_diff, std::abs(double{f[k]} - a[k]));
  std::printf("float 627_DequantizeLinear+GAP vs dequantised Reshape_103: max |diff| %.4f, "
              "cosine %.5f\n", max_diff, testing_scenes::Cosine(f, a));
  EXPECT_LE(max_diff, 1.5 * kMobileNetReshapeScale);
  EXPECT_GT(testing_scenes::Cosine(f, a), 0.999);

  // The default: the last float map (627_DequantizeLinear, 1280x7x7) as a 1+4+9 pyramid,
  // whose first 1280 values are the global means.
  EncoderSpec auto_spec;
  auto_spec.kind = "onnx";
  auto_spec.model_path = path;
  auto at_default_side = CreateOrDie(auto_spec);
  ASSERT_NE(at_default_side, nullptr);
  EXPECT_EQ(at_default_side->input_size(), kOnnxDefaultInputSize);
  EXPECT_EQ(at_default_side->dim(), 14 * 1280);
  auto_spec.input_size = 224;  // the side of the float reference above
  auto pyramid = CreateOrDie(auto_spec);
  ASSERT_NE(pyramid, nullptr);
  EXPECT_EQ(pyramid->output_layer(), "onnx_node!627_DequantizeLinear");
  EXPECT_EQ(pyramid->dim(), 14 * 1280);
  const std::vector<float> p = pyramid->Encode(kitchen).value().values;
  for (size_t k = 0; k < 1280; ++k) EXPECT_NEAR(p[k], f[k], 1e-5) << k;

  absl::StatusOr<std::vector<FeatureVector>> batch = enc->EncodeBatch({kitchen, stripes});
  ASSERT_TRUE(batch.ok()) << batch.status();
  EXPECT_EQ((*batch)[0].values, a);
  EXPECT_EQ((*batch)[1].values, b);
}

}  // namespace
}  // namespace concepttree::encoder
