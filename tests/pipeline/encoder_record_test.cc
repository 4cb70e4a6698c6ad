// pipeline::DescribeEncoder and EncoderForModel are inverses: what a model file records of its
// encoder rebuilds the same encoder (same version, same dimension) in the concept service, for
// the classic encoder and for an ONNX model read at two scales or with its own normalisation;
// a record that differs in anything that changes the features is refused; the ONNX file is
// found by its SHA-256, wherever it lies in the model directories.
#include "common/pipeline/encoder_record.h"

#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "common/encoder/onnx_encoder.h"
#include "common/util/sha256.h"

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

// A model trained on one machine runs on another that keeps the same file under another name
// in a model directory; a different file at the old path is never used.
TEST(EncoderRecord, AnOnnxFileIsFoundByItsBytesNotItsPath) {
  absl::StatusOr<std::string> made = encoder::testing_models::Make("tiny_conv");
  ASSERT_TRUE(made.ok()) << made.status();
  namespace fs = std::filesystem;
  const fs::path root = fs::path(encoder::testing_models::OutputDir()) / "found_by_hash";
  fs::remove_all(root);
  fs::create_directories(root / "trained_here");
  fs::create_directories(root / "deployed");
  const fs::path trained = root / "trained_here" / "features.onnx";
  fs::copy_file(*made, trained);
  encoder::EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = trained.string();
  spec.input_size = 16;
  auto enc = encoder::CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = DescribeEncoder(**enc, spec);
  EXPECT_EQ(info.kind(), v1::ENCODER_KIND_ONNX);
  EXPECT_EQ(info.model_sha256(), *util::Sha256OfFile(*made));

  // Another machine: the file is under another name in its model directory.
  fs::copy_file(*made, root / "deployed" / "tiny-v1.onnx");
  fs::remove(trained);
  auto back = EncoderForModel(info, {(root / "trained_here").string(), (root / "deployed").string()});
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ((*back)->version(), (*enc)->version());
  EXPECT_EQ((*back)->id(), (*enc)->id()) << "the id the model was trained with";

  // Nowhere: NOT_FOUND names the hash and where it looked.
  auto missing = EncoderForModel(info, {(root / "trained_here").string()});
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr(info.model_sha256()));
  EXPECT_THAT(missing.status().message(), HasSubstr("--onnx_model_dir"));

  // Other bytes at the trained path are not the model's file.
  std::ofstream(trained, std::ios::binary) << "not the model";
  EXPECT_EQ(EncoderForModel(info).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(EncoderForModel(info, {(root / "deployed").string()}).ok());
}

// Normalisation and int8 dequantisation are part of the record, so a model file rebuilds an
// encoder configured with them (the same version) and not the defaults.
TEST(EncoderRecord, NormalisationAndInt8DequantisationAreRecorded) {
  absl::StatusOr<std::string> path = encoder::testing_models::Make("tiny_conv");
  ASSERT_TRUE(path.ok()) << path.status();
  encoder::EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = *path;
  spec.input_size = 16;
  spec.mean = {0.5f, 0.5f, 0.5f};
  spec.stddev = {0.25f, 0.5f, 1.0f};
  spec.l2_normalize = true;
  spec.int8_output_scale = 0.125f;
  spec.int8_output_zero_point = -3;
  auto enc = encoder::CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = DescribeEncoder(**enc, spec);
  EXPECT_THAT(info.mean(), ::testing::ElementsAre(0.5f, 0.5f, 0.5f));
  EXPECT_THAT(info.stddev(), ::testing::ElementsAre(0.25f, 0.5f, 1.0f));
  EXPECT_TRUE(info.l2_normalize());
  EXPECT_FLOAT_EQ(info.int8_output_scale(), 0.125f);
  EXPECT_EQ(info.int8_output_zero_point(), -3);
  auto back = EncoderForModel(info);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ((*back)->version(), (*enc)->version());

  v1::EncoderInfo defaults = info;
  defaults.clear_mean();
  defaults.clear_stddev();
  defaults.set_l2_normalize(false);
  EXPECT_EQ(EncoderForModel(defaults).status().code(), absl::StatusCode::kFailedPrecondition);
  v1::EncoderInfo bad = info;
  bad.add_mean(0.1f);
  EXPECT_THAT(EncoderForModel(bad).status().message(), HasSubstr("encoder.mean holds 4 values"));
}

}  // namespace
}  // namespace concepttree::pipeline
