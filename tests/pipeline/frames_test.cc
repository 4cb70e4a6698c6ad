// pipeline::DescribeEncoder and EncoderForModel are inverses: what a model file records of its
// encoder rebuilds the same encoder (same version, same dimension) in the concept service, for
// the classic encoder and for an ONNX model read at two scales; a record that differs in
// anything that changes the features is refused.
#include "common/pipeline/frames.h"

#include "absl/strings/str_cat.h"
#include "common/encoder/onnx_encoder.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/encoder/test_models.h"

namespace concepttree::pipeline {
namespace {

using ::testing::HasSubstr;

TEST(EncoderRecord, ClassicRoundTrips) {
  const encoder::EncoderSpec spec;
  auto enc = encoder::CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = DescribeEncoder(**enc, spec);
  EXPECT_EQ(info.id(), "classic");
  EXPECT_TRUE(info.model_path().empty());
  auto back = EncoderForModel(info);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ((*back)->version(), (*enc)->version());
  EXPECT_EQ((*back)->dim(), (*enc)->dim());
}

TEST(EncoderRecord, OnnxAtTwoScalesRoundTrips) {
  absl::StatusOr<std::string> path = encoder::testing_models::Make("tiny_conv");
  ASSERT_TRUE(path.ok()) << path.status();
  encoder::EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = *path;
  spec.input_size = 32;
  spec.extra_input_sizes = {64};
  auto enc = encoder::CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = DescribeEncoder(**enc, spec);
  EXPECT_EQ(info.input_size(), 32);
  ASSERT_EQ(info.extra_input_sizes_size(), 1);
  EXPECT_EQ(info.extra_input_sizes(0), 64);
  EXPECT_EQ(info.pooling(), "pyramid");
  EXPECT_EQ(info.output_layer(), (*enc)->output_layer());
  auto back = EncoderForModel(info);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ((*back)->version(), (*enc)->version());
  EXPECT_EQ((*back)->dim(), (*enc)->dim());

  v1::EncoderInfo one_scale = info;
  one_scale.clear_extra_input_sizes();
  auto refused = EncoderForModel(one_scale);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("retrain the model"));
}

// The default side is recorded as the number it resolved to, so a model keeps its encoder when
// the default changes; a record without a side (files from before) reads at 224.
TEST(EncoderRecord, TheDefaultSideIsRecordedAndAnUnrecordedSideIs224) {
  absl::StatusOr<std::string> path = encoder::testing_models::Make("tiny_conv");
  ASSERT_TRUE(path.ok()) << path.status();
  encoder::EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = *path;
  auto enc = encoder::CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = DescribeEncoder(**enc, spec);
  EXPECT_EQ(info.input_size(), encoder::kOnnxDefaultInputSize);
  v1::EncoderInfo unrecorded = info;
  unrecorded.set_input_size(0);
  unrecorded.clear_version();
  auto back = EncoderForModel(unrecorded);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_THAT((*back)->version(), HasSubstr(absl::StrCat("input=", encoder::kOnnxInputSizeOfUnrecordedModels, ";")));
}

}  // namespace
}  // namespace concepttree::pipeline
