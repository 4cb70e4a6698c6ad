// Ingest: validation, preprocessing, latest frame, back-pressure with drop counting.
#include <atomic>
#include <chrono>
#include <thread>

#include <opencv2/core.hpp>

#include "common/image/image.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/ingest/ingest_core.h"

namespace concepttree::services {
namespace {

v1::Frame CameraFrame(int64_t seq, int w = 1280, int h = 720) {
  cv::Mat rgb(h, w, CV_8UC3, cv::Scalar(static_cast<int>(seq * 10 % 255), 80, 160));
  v1::Frame f;
  f.set_robot_id("panda-1");
  f.set_camera_id("side");
  f.set_sequence(seq);
  f.set_image(*image::EncodeImage(rgb, {.format = image::ImageFormat::kJpeg, .jpeg_quality = 80, .png_compression = 3}));
  f.set_encoding(v1::IMAGE_ENCODING_JPEG);
  return f;
}

TEST(IngestEngine, PreprocessesKeepsLatestAndStoresEverythingWhenTheStoreKeepsUp) {
  std::atomic<int> stored{0};
  IngestEngine engine({.queue_depth = 64, .backpressure_wait_ms = 200, .persist = true, .persist_untagged = true}, [&](const v1::Frame& f) {
    ++stored;
    v1::Frame out = f;
    out.set_frame_id(1000 + f.sequence());
    return absl::StatusOr<v1::Frame>(out);
  });
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(engine.Accept(CameraFrame(i)).ok());
  engine.Stop();  // drains the queue
  auto latest = engine.Latest("panda-1", "side", 0, 0);
  ASSERT_TRUE(latest.ok()) << latest.status();
  EXPECT_EQ(latest->sequence(), 5);
  EXPECT_EQ(latest->width(), 256);
  EXPECT_EQ(latest->height(), 256);
  EXPECT_EQ(latest->crop().x(), 280);
  EXPECT_EQ(latest->crop().side(), 720);
  EXPECT_EQ(latest->encoding(), v1::IMAGE_ENCODING_PNG);
  const v1::StreamStats st = engine.Stats("panda-1", "side");
  EXPECT_EQ(st.received(), 5);
  EXPECT_EQ(st.stored(), 5);
  EXPECT_EQ(st.dropped(), 0);
  EXPECT_EQ(stored.load(), 5);
}

TEST(IngestEngine, BackPressureDropsTheOldestWhenTheStoreLags) {
  IngestEngine engine({.queue_depth = 2, .backpressure_wait_ms = 5, .persist = true, .persist_untagged = true}, [&](const v1::Frame& f) {
    std::this_thread::sleep_for(std::chrono::milliseconds(60));  // a lagging store
    return absl::StatusOr<v1::Frame>(f);
  });
  for (int i = 1; i <= 12; ++i) ASSERT_TRUE(engine.Accept(CameraFrame(i, 320, 240)).ok());
  // The latest frame for decisions is never held back by the store.
  auto latest = engine.Latest("panda-1", "side", 0, 0);
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest->sequence(), 12);
  engine.Stop();
  const v1::StreamStats st = engine.Stats("panda-1", "side");
  EXPECT_EQ(st.received(), 12);
  EXPECT_GT(st.dropped(), 0);
  EXPECT_EQ(st.stored() + st.dropped(), 12);
  EXPECT_GT(st.mean_latency_ms(), 0);
}

TEST(IngestEngine, InvalidFramesAreCountedAndNamed) {
  IngestEngine engine({}, [](const v1::Frame& f) { return absl::StatusOr<v1::Frame>(f); });
  v1::Frame bad = CameraFrame(1);
  bad.set_image(bad.image().substr(0, 100));  // truncated JPEG
  const absl::Status s = engine.Accept(bad);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), ::testing::HasSubstr("frame 1 of panda-1/side"));
  v1::Frame no_robot = CameraFrame(2);
  no_robot.clear_robot_id();
  EXPECT_FALSE(engine.Accept(no_robot).ok());
  EXPECT_EQ(engine.Stats("panda-1", "side").invalid(), 1);
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 0).status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(engine.Accept(CameraFrame(3)).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_EQ(engine.Latest("panda-1", "side", 10, 0).status().code(), absl::StatusCode::kFailedPrecondition)
      << "older than max_age";
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 4).status().code(), absl::StatusCode::kUnavailable)
      << "not yet the wanted sequence";
  engine.Stop();
}

}  // namespace
}  // namespace concepttree::services
