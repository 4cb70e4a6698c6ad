#include "common/encoder/classic_encoder.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include "common/image/image.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/encoder/scenes.h"
#include <opencv2/imgproc.hpp>

namespace concepttree::encoder {
namespace {

using testing_scenes::Distance;
using testing_scenes::RenderPreprocessed;
using testing_scenes::Scene;
using ::testing::HasSubstr;

double Norm(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += static_cast<double>(x) * x;
  return std::sqrt(s);
}

std::vector<float> EncodeOrDie(const Encoder& enc, const cv::Mat& rgb) {
  absl::StatusOr<FeatureVector> f = enc.Encode(rgb);
  EXPECT_TRUE(f.ok()) << f.status();
  return f.ok() ? f->values : std::vector<float>();
}

TEST(ClassicEncoder, Has512UnitNormDimensionsAndIdentity) {
  ClassicEncoder enc;
  EXPECT_EQ(enc.dim(), 512);
  EXPECT_EQ(enc.id(), "classic");
  EXPECT_EQ(enc.version(), kClassicEncoderVersion);
  for (const cv::Mat& img :
       {RenderPreprocessed({}), cv::Mat(256, 256, CV_8UC3, cv::Scalar(0, 0, 0)),
        cv::Mat(256, 256, CV_8UC3, cv::Scalar(255, 255, 255)),
        cv::Mat(256, 256, CV_8UC3, cv::Scalar(128, 128, 128))}) {
    absl::StatusOr<FeatureVector> f = enc.Encode(img);
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_EQ(f->values.size(), 512u);
    EXPECT_NEAR(Norm(f->values), 1.0, 1e-5);
    EXPECT_EQ(f->encoder_id, "classic");
    EXPECT_EQ(f->encoder_version, kClassicEncoderVersion);
    for (float v : f->values) ASSERT_TRUE(std::isfinite(v));
  }
}

TEST(ClassicEncoder, IsDeterministicAcrossCallsAndInstances) {
  const cv::Mat img = RenderPreprocessed({.noise_seed = 7});
  ClassicEncoder a, b;
  const std::vector<float> first = EncodeOrDie(a, img);
  EXPECT_EQ(EncodeOrDie(a, img), first);  // bitwise
  EXPECT_EQ(EncodeOrDie(b, img), first);
  EXPECT_EQ(EncodeOrDie(a, img.clone()), first);
}

TEST(ClassicEncoder, BatchEqualsSingle) {
  ClassicEncoder enc;
  const std::vector<cv::Mat> images = {RenderPreprocessed({}),
                                       RenderPreprocessed({.fridge_open = true}),
                                       RenderPreprocessed({.cup_dark_liquid = true})};
  absl::StatusOr<std::vector<FeatureVector>> batch = enc.EncodeBatch(images);
  ASSERT_TRUE(batch.ok()) << batch.status();
  ASSERT_EQ(batch->size(), images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    EXPECT_EQ((*batch)[i].values, EncodeOrDie(enc, images[i])) << "image " << i;
  }
  absl::StatusOr<std::vector<FeatureVector>> empty = enc.EncodeBatch({});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

TEST(ClassicEncoder, BatchNamesTheBadImage) {
  ClassicEncoder enc;
  absl::StatusOr<std::vector<FeatureVector>> r =
      enc.EncodeBatch({RenderPreprocessed({}), cv::Mat(8, 8, CV_8UC1)});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("image 1 of 2"));
}

TEST(ClassicEncoder, RejectsNonRgb8Input) {
  ClassicEncoder enc;
  for (const cv::Mat& bad : {cv::Mat(), cv::Mat(16, 16, CV_8UC1), cv::Mat(16, 16, CV_32FC3),
                             cv::Mat(16, 16, CV_8UC4)}) {
    absl::StatusOr<FeatureVector> r = enc.Encode(bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), HasSubstr("classic encoder input"));
  }
}

TEST(ClassicEncoder, AcceptsOtherSizesWithNearlyTheSameFeatures) {
  ClassicEncoder enc;
  const cv::Mat img = RenderPreprocessed({});
  cv::Mat big;
  cv::resize(img, big, cv::Size(512, 512), 0, 0, cv::INTER_LINEAR);
  const std::vector<float> a = EncodeOrDie(enc, img);
  const std::vector<float> b = EncodeOrDie(enc, big);
  EXPECT_GT(testing_scenes::Cosine(a, b), 0.98);
}

TEST(ClassicEncoder, DifferentImagesGiveDifferentVectors) {
  ClassicEncoder enc;
  const cv::Mat red(256, 256, CV_8UC3, cv::Scalar(255, 0, 0));
  const cv::Mat blue(256, 256, CV_8UC3, cv::Scalar(0, 0, 255));
  EXPECT_GT(Distance(EncodeOrDie(enc, red), EncodeOrDie(enc, blue)), 0.3);
  EXPECT_GT(Distance(EncodeOrDie(enc, RenderPreprocessed({})),
                     EncodeOrDie(enc, RenderPreprocessed({.fridge_open = true}))),
            0.05);
}

// Channel order matters: the encoder must read channel 0 as red.
TEST(ClassicEncoder, DistinguishesRgbFromBgr) {
  ClassicEncoder enc;
  const cv::Mat rgb = RenderPreprocessed({});
  cv::Mat swapped;
  cv::cvtColor(rgb, swapped, cv::COLOR_RGB2BGR);
  EXPECT_GT(Distance(EncodeOrDie(enc, rgb), EncodeOrDie(enc, swapped)), 0.1);
}

// Each scene cue must move the feature well beyond what camera noise does:
// the concept layer is linear in these features.
TEST(ClassicEncoder, SceneCuesStandOutAboveCameraNoise) {
  ClassicEncoder enc;
  auto features = [&](const Scene& s) { return EncodeOrDie(enc, RenderPreprocessed(s)); };
  const Scene base{.noise_seed = 11};
  const std::vector<float> h = features(base);
  double noise = 0.0;
  for (uint64_t seed : {12, 13, 14}) {
    Scene other = base;
    other.noise_seed = seed;
    noise = std::max(noise, Distance(h, features(other)));
  }
  struct Cue {
    const char* name;
    Scene scene;
  };
  const std::vector<Cue> cues = {
      {"fridge door open", {.fridge_open = true, .noise_seed = 21}},
      {"fruit moved along the counter", {.fruit_x = 900, .noise_seed = 22}},
      {"dark liquid in the cup", {.cup_dark_liquid = true, .noise_seed = 23}},
  };
  std::printf("classic encoder: camera-noise distance %.4f\n", noise);
  for (const Cue& cue : cues) {
    const double d = Distance(h, features(cue.scene));
    std::printf("  %-32s distance %.4f (%.1fx noise)\n", cue.name, d, d / noise);
    EXPECT_GT(d, 3.0 * noise) << cue.name;
  }
  // Informational: a global lighting change is a nuisance the paper varies at
  // test time; it moves the vector too (in other directions than the cues).
  for (float light : {0.85f, 1.15f}) {
    std::printf("  lighting x%.2f                   distance %.4f\n", light,
                Distance(h, features({.light = light, .noise_seed = 24})));
  }
}

// Pins the feature definition to the version string: if this fails after an
// intended change, bump kClassicEncoderVersion and update the values below.
TEST(ClassicEncoder, FingerprintMatchesVersion) {
  ClassicEncoder enc;
  const std::vector<float> h =
      EncodeOrDie(enc, RenderPreprocessed({.fridge_open = true,
                                           .cup_dark_liquid = true,
                                           .light = 0.7f,
                                           .noise_seed = 9}));
  ASSERT_EQ(h.size(), 512u);
  double block_sums[4] = {0, 0, 0, 0};
  const int ends[4] = {256, 320, 448, 512};
  for (int i = 0, b = 0; i < 512; ++i) {
    if (i == ends[b]) ++b;
    block_sums[b] += h[i];
  }
  std::printf("fingerprint: %.6f %.6f %.6f %.6f\n", block_sums[0], block_sums[1], block_sums[2],
              block_sums[3]);
  const double expected[4] = {4.585940, 0.816596, 5.096161, 1.416364};
  for (int b = 0; b < 4; ++b) {
    EXPECT_NEAR(block_sums[b], expected[b], 2e-3)
        << "block " << b << " of version " << kClassicEncoderVersion
        << ": features changed; bump kClassicEncoderVersion and update this fingerprint";
  }
}

}  // namespace
}  // namespace concepttree::encoder
