// A side-camera recording (an mp4 written here with OpenCV's VideoWriter, or a folder of
// images) and its skill segments turned into an episode: 10 Hz windows of at most 50 frames
// from each skill's start, centre-cropped and resized; every bad input named.
#include "common/recording/camera_recording.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "common/image/image.h"
#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace concepttree::recording {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// Frame i of the recording is flat grey at level 2*i (so a kept frame tells its source index).
cv::Mat Frame(int i, int width = 320, int height = 240) {
  return cv::Mat(height, width, CV_8UC3, cv::Scalar::all((2 * i) % 250));
}

class CameraRecording : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / absl::StrCat("ct_camrec_", ::getpid(), "_",
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    options_.task = "heat-bread";
    options_.concepts = {"microwave_door_open", "bread_on_plate"};
    options_.skills = {"open(microwave)", "move(bread, microwave)", "close(microwave)"};
  }
  void TearDown() override { fs::remove_all(dir_); }

  // 120 frames at 20 fps (6 s) as an mp4.
  std::string WriteVideo(int frames = 120, double fps = 20) {
    const std::string path = (dir_ / "run.mp4").string();
    cv::VideoWriter w(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, cv::Size(320, 240));
    EXPECT_TRUE(w.isOpened()) << "OpenCV cannot write mp4 here";
    for (int i = 0; i < frames; ++i) w.write(Frame(i));
    return path;
  }

  std::vector<SkillSegment> Segments(const std::string& csv) {
    auto s = ParseSegments(csv, "segments.csv");
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : std::vector<SkillSegment>{};
  }

  static double Level(const cv::Mat& rgb) { return cv::mean(rgb)[0]; }

  fs::path dir_;
  CameraImportOptions options_;
};

TEST_F(CameraRecording, AVideoBecomesTenHertzWindowsFromEachSkillsStart) {
  const std::string video = WriteVideo();
  auto r = RecordingFromVideo(video, Segments("skill,start_frame\nopen(microwave),0\n\"move(bread, microwave)\",30\n"
                                              "close(microwave),100\n"),
                              options_);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->windows.size(), 3u);
  // 20 fps -> 10 Hz: every second frame, until the next skill starts (or the recording ends).
  EXPECT_EQ(r->windows[0].num_frames, 15);  // frames 0, 2, ..., 28
  EXPECT_EQ(r->windows[1].num_frames, 35);  // frames 30, 32, ..., 98
  EXPECT_EQ(r->windows[2].num_frames, 10);  // frames 100, ..., 118
  EXPECT_EQ(r->windows[1].first_frame, 15);
  EXPECT_EQ(r->windows[2].first_frame, 50);
  EXPECT_EQ(r->windows[1].skill, "move(bread, microwave)");
  EXPECT_NEAR(Level(r->windows[1].images[0]), 60, 6);   // source frame 30
  EXPECT_NEAR(Level(r->windows[1].images[5]), 80, 6);   // source frame 40
  EXPECT_NEAR(Level(r->windows[2].images[9]), 236, 6);  // source frame 118
  for (const RecordedWindow& w : r->windows)
    for (const cv::Mat& m : w.images) {
      EXPECT_EQ(m.cols, image::kFrameSide);
      EXPECT_EQ(m.rows, image::kFrameSide);
    }
  EXPECT_EQ(r->source_width, 320);
  EXPECT_EQ(r->crop.side, 240);  // the centre square of the camera frame
  EXPECT_EQ(r->crop.x, 40);
  EXPECT_EQ(r->provenance.source, "recorded");
  EXPECT_EQ(r->frame_rate_hz, 10);

  // The same in seconds; a long skill keeps only its first 50 frames.
  auto s = RecordingFromVideo(video, Segments("skill,start_s\nopen(microwave),0\nclose(microwave),5.5\n"), options_);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->windows[0].num_frames, 50);  // 5.5 s of skill at 10 Hz, cut at 50
  EXPECT_EQ(s->windows[1].num_frames, 5);   // frames 110 .. 118

  // It writes as an episode directory and reads back.
  ASSERT_TRUE(WriteEpisodeDir(*r, (dir_ / "episode").string()).ok());
  auto back = ReadEpisodeDir((dir_ / "episode").string());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->num_frames(), 60);
}

TEST_F(CameraRecording, AFolderOfImagesIsTakenInFileNameOrder) {
  for (int i = 0; i < 40; ++i) {
    std::vector<uint8_t> png;
    cv::imencode(".png", Frame(i, 200, 300), png);  // portrait: the crop is vertical
    std::ofstream(dir_ / absl::StrCat("img_", i < 10 ? "0" : "", i, ".png"), std::ios::binary)
        .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  }
  std::ofstream(dir_ / "notes.txt") << "not an image, not a frame";
  options_.fps = 10;
  auto r = RecordingFromFrameFolder(dir_.string(), Segments("skill,start_frame\nopen(microwave),3\nclose(microwave),20\n"),
                                    options_);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->windows[0].num_frames, 17);
  EXPECT_EQ(r->windows[1].num_frames, 20);
  EXPECT_EQ(Level(r->windows[0].images[0]), 6);   // img_03
  EXPECT_EQ(Level(r->windows[1].images[0]), 40);  // img_20
  EXPECT_EQ(r->crop.y, 50);

  options_.fps = 0;
  EXPECT_THAT(RecordingFromFrameFolder(dir_.string(), Segments("skill,start_frame\nopen(microwave),0\n"), options_)
                  .status().message(), HasSubstr("unknown; give it (--fps N)"));
  options_.fps = 10;
  std::ofstream(dir_ / "img_05.png", std::ios::binary) << "truncated";
  EXPECT_THAT(RecordingFromFrameFolder(dir_.string(), Segments("skill,start_frame\nopen(microwave),0\n"), options_)
                  .status().message(), HasSubstr("img_05.png' is not a readable image"));
}

TEST_F(CameraRecording, BadSegmentsAndRecordingsAreNamed) {
  const std::string video = WriteVideo(60);
  const auto refused = [&](const std::string& csv) {
    auto r = RecordingFromVideo(video, Segments(csv), options_);
    EXPECT_FALSE(r.ok()) << csv;
    return std::string(r.status().message());
  };
  EXPECT_THAT(refused("skill,start_frame\nteleport(bread),0\n"),
              HasSubstr("segments line 2: unknown skill 'teleport(bread)' (task 'heat-bread' has: open(microwave)"));
  EXPECT_THAT(refused("skill,start_frame\nopen(microwave),20\nclose(microwave),10\n"),
              HasSubstr("segments line 3: 'close(microwave)' starts at frame 10, not after the previous skill (frame 20)"));
  EXPECT_THAT(refused("skill,start_frame\nopen(microwave),0\nclose(microwave),75\n"),
              HasSubstr("segments line 3: 'close(microwave)' starts at frame 75 but video"));
  EXPECT_THAT(refused("skill,start_s\nopen(microwave),0\nclose(microwave),3.5\n"), HasSubstr("starts at frame 70"));
  EXPECT_THAT(refused("skill,start_frame\n"), HasSubstr("lists no skill"));
  EXPECT_THAT(ParseSegments("name,frame\nopen(microwave),0\n", "seg.csv").status().message(),
              HasSubstr("seg.csv: the header must be 'skill,start_frame' or 'skill,start_s', got 'name,frame'"));
  EXPECT_THAT(ParseSegments("skill,start_frame\nopen(microwave),1.5\n", "seg.csv").status().message(),
              HasSubstr("seg.csv line 2: start_frame must be a whole number >= 0"));
  EXPECT_THAT(ParseSegments("skill,start_frame\n,3\n", "seg.csv").status().message(), HasSubstr("the skill is empty"));
  EXPECT_FALSE(ParseSegments("skill,start_s\nopen(microwave),soon\n", "seg.csv").ok());

  const auto segments = Segments("skill,start_frame\nopen(microwave),0\n");
  EXPECT_THAT(RecordingFromVideo((dir_ / "missing.mp4").string(), segments, options_).status().message(),
              HasSubstr("cannot read video"));
  std::ofstream(dir_ / "junk.mp4") << "not a video at all";
  EXPECT_THAT(RecordingFromVideo((dir_ / "junk.mp4").string(), segments, options_).status().message(),
              HasSubstr("cannot read video"));
  options_.fps = 5;  // a 5 Hz camera cannot give 10 Hz windows
  EXPECT_THAT(RecordingFromVideo(video, segments, options_).status().message(),
              HasSubstr("runs at 5 frames/s; it cannot be resampled to 10 Hz"));
}

}  // namespace
}  // namespace concepttree::recording
