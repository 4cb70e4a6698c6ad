#include <memory>
#include <string>

#include "common/encoder/classic_encoder.h"
#include "common/encoder/encoder.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/encoder/test_models.h"

namespace concepttree::encoder {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

TEST(EncoderFactory, DefaultSpecIsTheClassicEncoder) {
  absl::StatusOr<std::unique_ptr<Encoder>> enc = CreateEncoder(EncoderSpec{});
  ASSERT_TRUE(enc.ok()) << enc.status();
  EXPECT_EQ((*enc)->id(), "classic");
  EXPECT_EQ((*enc)->dim(), kClassicDim);
  EXPECT_EQ((*enc)->version(), kClassicEncoderVersion);
  EncoderSpec spec;
  spec.input_size = 256;
  EXPECT_TRUE(CreateEncoder(spec).ok());
}

TEST(EncoderFactory, UnknownKindNamesTheAlternatives) {
  EncoderSpec spec;
  spec.kind = "resnet";
  absl::StatusOr<std::unique_ptr<Encoder>> enc = CreateEncoder(spec);
  ASSERT_FALSE(enc.ok());
  EXPECT_EQ(enc.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(enc.status().message(),
              AllOf(HasSubstr("'resnet'"), HasSubstr("\"classic\""), HasSubstr("\"onnx\"")));
  spec.kind = "";
  EXPECT_FALSE(CreateEncoder(spec).ok());
}

TEST(EncoderFactory, ClassicRejectsOnnxOnlyOptions) {
  EncoderSpec spec;
  spec.model_path = "model.onnx";
  absl::StatusOr<std::unique_ptr<Encoder>> enc = CreateEncoder(spec);
  ASSERT_FALSE(enc.ok());
  EXPECT_THAT(enc.status().message(), AllOf(HasSubstr("model.onnx"), HasSubstr("kind \"onnx\"")));
  spec = EncoderSpec{};
  spec.input_size = 224;
  enc = CreateEncoder(spec);
  ASSERT_FALSE(enc.ok());
  EXPECT_THAT(enc.status().message(), HasSubstr("got 224"));
}

TEST(EncoderFactory, BuildsOnnxEncoders) {
  absl::StatusOr<std::string> path = testing_models::Make("tiny_conv");
  ASSERT_TRUE(path.ok()) << path.status();
  EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = *path;
  spec.input_size = 16;
  absl::StatusOr<std::unique_ptr<Encoder>> enc = CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  EXPECT_EQ((*enc)->dim(), 14 * 4);  // the conv map's 1x1 + 2x2 + 3x3 pyramid (the default)
  EXPECT_EQ((*enc)->id(), "onnx:tiny_conv");
  EXPECT_EQ((*enc)->output_layer(), "onnx_node!conv1");
  absl::StatusOr<FeatureVector> f = (*enc)->Encode(cv::Mat(20, 20, CV_8UC3, cv::Scalar(1, 2, 3)));
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->values.size(), 14u * 4u);

  spec.model_path = "missing.onnx";
  enc = CreateEncoder(spec);
  ASSERT_FALSE(enc.ok());
  EXPECT_EQ(enc.status().code(), absl::StatusCode::kNotFound);
}

TEST(EncoderFactory, L2NormalizeInPlace) {
  std::vector<float> v = {3.0f, 4.0f};
  L2NormalizeInPlace(v);
  EXPECT_FLOAT_EQ(v[0], 0.6f);
  EXPECT_FLOAT_EQ(v[1], 0.8f);
  std::vector<float> zero = {0.0f, 0.0f};
  L2NormalizeInPlace(zero);
  EXPECT_EQ(zero, (std::vector<float>{0.0f, 0.0f}));
}

}  // namespace
}  // namespace concepttree::encoder
