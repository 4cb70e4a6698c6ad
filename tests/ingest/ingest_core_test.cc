// Ingest: validation, preprocessing, latest frame, back-pressure with drop counting.
#include <atomic>
#include <cstdint>
#include <chrono>
#include <thread>

#include <opencv2/core.hpp>

#include "common/image/image.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/log_fields.h"
#include "services/ingest/ingest_core.h"

namespace concepttree::services {
namespace {

v1::Frame CameraFrame(int64_t seq, int w = 1280, int h = 720) {
  cv::Mat rgb(h, w, CV_8UC3, cv::Scalar(static_cast<int>(seq % 255 * 10 % 255), 80, 160));  // no overflow at 2^63-1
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
    // The store gets PNG; the decision path keeps the raw pixels.
    EXPECT_EQ(f.encoding(), v1::IMAGE_ENCODING_PNG);
    auto png = image::DecodeImage(f.image());
    EXPECT_TRUE(png.ok() && png->cols == 256 && png->rows == 256);
    ++stored;
    v1::Frame out = f;
    out.set_frame_id(1000 + f.sequence());
    return absl::StatusOr<v1::Frame>(out);
  });
  StreamCursor stream;
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(engine.Accept(CameraFrame(i), stream).ok());
  engine.Stop();  // drains the queue
  auto latest = engine.Latest("panda-1", "side", 0, 0);
  ASSERT_TRUE(latest.ok()) << latest.status();
  EXPECT_EQ(latest->sequence(), 5);
  EXPECT_EQ(latest->width(), 256);
  EXPECT_EQ(latest->height(), 256);
  EXPECT_EQ(latest->crop().x(), 280);
  EXPECT_EQ(latest->crop().side(), 720);
  EXPECT_EQ(latest->encoding(), v1::IMAGE_ENCODING_RAW_RGB8) << "decoded once, at ingest";
  EXPECT_EQ(latest->image().size(), 256u * 256u * 3u);
  EXPECT_EQ(latest->frame_id(), 1005) << "the stored id reaches the latest frame";
  EXPECT_GT(latest->ingest_ms(), 0);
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
  StreamCursor stream;
  for (int i = 1; i <= 12; ++i) ASSERT_TRUE(engine.Accept(CameraFrame(i, 320, 240), stream).ok());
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
  StreamCursor stream;
  const absl::Status s = engine.Accept(bad, stream);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), ::testing::HasSubstr("frame 1 of panda-1/side"));
  v1::Frame no_robot = CameraFrame(2);
  no_robot.clear_robot_id();
  EXPECT_FALSE(engine.Accept(no_robot, stream).ok());
  EXPECT_EQ(engine.Stats("panda-1", "side").invalid(), 1);
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 0).status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(engine.Accept(CameraFrame(3), stream).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_EQ(engine.Latest("panda-1", "side", 10, 0).status().code(), absl::StatusCode::kFailedPrecondition)
      << "older than max_age";
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 4).status().code(), absl::StatusCode::kUnavailable)
      << "not yet the wanted sequence";
  engine.Stop();
}

v1::GetLatestFrameRequest Wait(int64_t min_sequence, int64_t wait_ms, int64_t stored_wait_ms = 0) {
  v1::GetLatestFrameRequest q;
  q.set_robot_id("panda-1");
  q.set_camera_id("side");
  q.set_min_sequence(min_sequence);
  q.set_wait_ms(wait_ms);
  q.set_stored_wait_ms(stored_wait_ms);
  return q;
}

double MsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// Push, not poll: a waiting request is answered when the frame it waits for arrives.
TEST(IngestEngine, AWaitingRequestIsAnsweredByTheFrameItWaitsFor) {
  IngestEngine engine({.persist = false}, [](const v1::Frame& f) { return absl::StatusOr<v1::Frame>(f); });
  StreamCursor stream;
  ASSERT_TRUE(engine.Accept(CameraFrame(1, 320, 240), stream).ok());
  std::thread camera([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_TRUE(engine.Accept(CameraFrame(2, 320, 240), stream).ok());
  });
  const auto asked = std::chrono::steady_clock::now();
  auto f = engine.Latest(Wait(2, 8000));
  const double waited = MsSince(asked);
  camera.join();
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->frame().sequence(), 2);
  EXPECT_GE(waited, 90);
  EXPECT_LT(waited, 7000) << "answered by the frame, not by the end of the wait";
  // No frame comes: the wait ends with the reason.
  const auto again = std::chrono::steady_clock::now();
  auto none = engine.Latest(Wait(3, 120));
  EXPECT_EQ(none.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(none.status().message()), ::testing::HasSubstr("waiting for 3"));
  EXPECT_GE(MsSince(again), 110);
  // A caller that gives up ends its wait.
  std::atomic<bool> gone{false};
  std::thread give_up([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    gone = true;
  });
  const auto cancelled_at = std::chrono::steady_clock::now();
  EXPECT_FALSE(engine.Latest(Wait(3, 8000), [&] { return gone.load(); }).ok());
  EXPECT_LT(MsSince(cancelled_at), 7000);
  give_up.join();
  engine.Stop();
}

// stored_wait_ms: the answer waits for the store's frame id, and only for a frame that will be
// stored.
TEST(IngestEngine, AWaitingRequestGetsTheStoredFrameIdOnceTheStoreHasIt) {
  IngestEngine engine({.persist = true, .persist_untagged = false}, [](const v1::Frame& f) {
    std::this_thread::sleep_for(std::chrono::milliseconds(80));  // the store's commit
    v1::Frame out = f;
    out.set_frame_id(500 + f.sequence());
    return absl::StatusOr<v1::Frame>(out);
  });
  StreamCursor stream;
  v1::Frame tagged = CameraFrame(1, 320, 240);
  tagged.set_episode_id("ep-1");
  ASSERT_TRUE(engine.Accept(tagged, stream).ok());
  auto at_once = engine.Latest(Wait(1, 8000, 0));
  ASSERT_TRUE(at_once.ok());
  EXPECT_EQ(at_once->frame().frame_id(), 0) << "no stored wait asked: answered before the commit";
  EXPECT_TRUE(at_once->will_be_stored());
  auto stored = engine.Latest(Wait(1, 8000, 4000));
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->frame().frame_id(), 501);
  // A frame outside any episode is not stored: no wait for an id that never comes.
  ASSERT_TRUE(engine.Accept(CameraFrame(2, 320, 240), stream).ok());
  const auto asked = std::chrono::steady_clock::now();
  auto untagged = engine.Latest(Wait(2, 8000, 4000));
  ASSERT_TRUE(untagged.ok());
  EXPECT_EQ(untagged->frame().frame_id(), 0);
  EXPECT_FALSE(untagged->will_be_stored());
  EXPECT_LT(MsSince(asked), 3000);
  engine.Stop();
}

TEST(IngestEngine, AStreamKeepsItsRobotAndIncreasingSequences) {
  IngestEngine engine({.persist = false, .max_sequence_gap = 1000}, [](const v1::Frame& f) { return absl::StatusOr<v1::Frame>(f); });
  StreamCursor stream;
  ASSERT_TRUE(engine.Accept(CameraFrame(10, 320, 240), stream).ok());
  // A frame naming another robot inside panda-1's stream.
  v1::Frame other = CameraFrame(11, 320, 240);
  other.set_robot_id("panda-2");
  absl::Status s = engine.Accept(other, stream);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), ::testing::HasSubstr("names panda-2/side but this stream is panda-1/side"));
  EXPECT_EQ(engine.Latest("panda-2", "side", 0, 0).status().code(), absl::StatusCode::kNotFound);
  // Replayed, out of order, and a forged jump to 2^63-1.
  EXPECT_THAT(std::string(engine.Accept(CameraFrame(10, 320, 240), stream).message()),
              ::testing::HasSubstr("does not follow the stream's last sequence 10"));
  EXPECT_THAT(std::string(engine.Accept(CameraFrame(INT64_MAX, 320, 240), stream).message()),
              ::testing::HasSubstr("more than 1000 ahead"));
  EXPECT_THAT(std::string(engine.Accept(CameraFrame(-5, 320, 240), stream).message()),
              ::testing::HasSubstr("negative sequence"));
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 0)->sequence(), 10);
  EXPECT_EQ(engine.Stats("panda-1", "side").invalid(), 3);
  ASSERT_TRUE(engine.Accept(CameraFrame(12, 320, 240), stream).ok());
  // The camera restarts: a new stream may begin lower, and its frames are the latest.
  StreamCursor restarted;
  ASSERT_TRUE(engine.Accept(CameraFrame(0, 320, 240), restarted).ok());
  EXPECT_EQ(engine.Latest("panda-1", "side", 0, 0)->sequence(), 0);
  engine.Stop();
}

TEST(IngestEngine, IdsThatCouldForgeLogLinesOrPathsAreRefused) {
  IngestEngine engine({.persist = false}, [](const v1::Frame& f) { return absl::StatusOr<v1::Frame>(f); });
  StreamCursor stream;
  v1::Frame f = CameraFrame(1, 320, 240);
  f.set_robot_id("panda-1\n{\"event\":\"estop_reset\"}");
  EXPECT_THAT(std::string(engine.Accept(f, stream).message()), ::testing::HasSubstr("frame robot_id has character 10"));
  f = CameraFrame(1, 320, 240);
  f.set_camera_id("../side");
  EXPECT_THAT(std::string(engine.Accept(f, stream).message()), ::testing::HasSubstr("frame camera_id has character 47"));
  f = CameraFrame(1, 320, 240);
  f.set_episode_id(std::string(65, 'e'));
  EXPECT_THAT(std::string(engine.Accept(f, stream).message()), ::testing::HasSubstr("frame episode_id is 65 characters"));
  EXPECT_FALSE(stream.started);
  engine.Stop();
}

TEST(IngestEngine, TheNumberOfStreamsIsBounded) {
  IngestEngine engine({.persist = false, .max_streams = 2}, [](const v1::Frame& f) { return absl::StatusOr<v1::Frame>(f); });
  for (const char* robot : {"panda-1", "panda-2"}) {
    StreamCursor stream;
    v1::Frame f = CameraFrame(1, 64, 48);
    f.set_robot_id(robot);
    ASSERT_TRUE(engine.Accept(f, stream).ok()) << robot;
  }
  StreamCursor third;
  v1::Frame f = CameraFrame(1, 64, 48);
  f.set_robot_id("panda-3");
  const absl::Status s = engine.Accept(f, third);
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(s.message()), ::testing::HasSubstr("at most 2"));
  EXPECT_EQ(engine.AllStats().size(), 2u);
  EXPECT_EQ(engine.Stats("panda-9", "side").received(), 0) << "asking about a stream does not create it";
  EXPECT_EQ(engine.AllStats().size(), 2u);
  engine.Stop();
}

TEST(LogFields, InvalidUtf8IsReplacedNotThrown) {
  std::string line;
  EXPECT_NO_THROW(line = LogFields({{"error", std::string("bad \xff\xfe bytes")}}));
  EXPECT_THAT(line, ::testing::HasSubstr("\"error\":\"bad"));
}

}  // namespace
}  // namespace concepttree::services
