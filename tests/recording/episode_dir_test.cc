// The episode directory on its own (no simulator, no task catalogue): a recording made by
// hand, as a lab's recorder would write one, round-trips; the vocabulary a caller gives is
// what concepts and skills are checked against; the simulator's sections pass through
// untouched; file names cannot leave the directory.
#include "common/recording/episode_dir.h"

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::recording {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Json = nlohmann::json;

fs::path TempDir(const std::string& name) {
  const fs::path p = fs::path(::testing::TempDir()) / absl::StrCat("ct_recording_", ::getpid(), "_", name);
  fs::remove_all(p);
  return p;
}

// A recorded (not simulated) episode of two skills, 3 and 2 frames of 8x6 pixels, labelled
// on every frame by an OpenAI-compatible VLM.
Recording Recorded() {
  Recording rec;
  rec.task = "sort-cups";
  rec.split = "test";
  rec.seed = 7;
  rec.frame_rate_hz = 15;
  rec.window_frames = 3;
  rec.concepts = {"cup_on_tray", "tray_visible"};
  rec.storage = FrameStorage::kFull;
  rec.frame_width = 8;
  rec.frame_height = 6;
  rec.source_width = 8;
  rec.source_height = 6;
  rec.crop = {1, 0, 6};
  rec.provenance = {.source = "recorded", .generator = "lab recorder", .generator_version = 3, .note = "bench 2"};
  rec.annotator = AnnotatorRecord{.id = "openai", .kind = "gpt-5.1", .labelled_frames = "every_frame"};
  const int lengths[] = {3, 2};
  int first = 0;
  for (int w = 0; w < 2; ++w) {
    RecordedWindow& win = rec.windows.emplace_back();
    win.step = w;
    win.skill = w == 0 ? "pick(cup)" : "place(cup, tray)";
    win.first_frame = first;
    win.num_frames = lengths[w];
    for (int f = 0; f < win.num_frames; ++f) {
      win.images.emplace_back(6, 8, CV_8UC3, cv::Scalar(20 * (first + f), 100, 200));
      win.labels.push_back({static_cast<uint8_t>(w), 1});
    }
    first += win.num_frames;
  }
  return rec;
}

TaskVocabulary SortCups() { return {.concepts = {"cup_on_tray", "tray_visible"}, .skills = {"pick(cup)", "place(cup, tray)"}}; }

TEST(EpisodeDir, ARecordedEpisodeRoundTripsWithoutATaskCatalogue) {
  const fs::path dir = TempDir("roundtrip");
  const Recording rec = Recorded();
  ASSERT_TRUE(WriteEpisodeDir(rec, dir.string()).ok());
  EXPECT_TRUE(fs::exists(dir / "frames" / "000004.png"));
  auto back = ReadEpisodeDir(dir.string());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->task, "sort-cups");
  EXPECT_EQ(back->split, "test");
  EXPECT_EQ(back->seed, 7u);
  EXPECT_EQ(back->frame_rate_hz, 15);
  EXPECT_EQ(back->window_frames, 3);
  EXPECT_EQ(back->concepts, rec.concepts);
  EXPECT_EQ(back->storage, FrameStorage::kFull);
  EXPECT_EQ(back->crop, rec.crop);
  EXPECT_EQ(back->provenance.source, "recorded");
  EXPECT_EQ(back->provenance.generator_version, 3);
  ASSERT_TRUE(back->annotator.has_value());
  EXPECT_EQ(back->annotator->kind, "gpt-5.1");
  EXPECT_EQ(back->annotator->labelled_frames, "every_frame");
  EXPECT_TRUE(back->simulator.empty());
  ASSERT_EQ(back->windows.size(), 2u);
  EXPECT_EQ(back->num_frames(), 5);
  for (size_t w = 0; w < 2; ++w) {
    EXPECT_EQ(back->windows[w].skill, rec.windows[w].skill);
    EXPECT_EQ(back->windows[w].labels, rec.windows[w].labels);
    EXPECT_TRUE(back->windows[w].truth.empty());
    ASSERT_EQ(back->windows[w].images.size(), rec.windows[w].images.size());
    for (size_t f = 0; f < rec.windows[w].images.size(); ++f)
      EXPECT_EQ(cv::norm(back->windows[w].images[f], rec.windows[w].images[f], cv::NORM_INF), 0.0);
  }
  EXPECT_EQ(back->windows[1].files[0], "frames/000003.png");
  // With a vocabulary that has the task's words, the same directory reads the same.
  EXPECT_TRUE(ReadEpisodeDir(dir.string(), {.vocabulary = [](const std::string&) { return SortCups(); }}).ok());
}

TEST(EpisodeDir, TheCallersVocabularyChecksConceptsAndSkills) {
  const fs::path dir = TempDir("vocabulary");
  ASSERT_TRUE(WriteEpisodeDir(Recorded(), dir.string()).ok());
  auto read = [&](TaskVocabulary v) {
    return ReadEpisodeDir(dir.string(), {.load_frames = false, .vocabulary = [v](const std::string&) { return v; }})
        .status();
  };
  TaskVocabulary fewer_skills = SortCups();
  fewer_skills.skills.pop_back();
  absl::Status s = read(fewer_skills);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("skills[1]: unknown skill 'place(cup, tray)' for task sort-cups"));
  TaskVocabulary reordered = SortCups();
  std::swap(reordered.concepts[0], reordered.concepts[1]);
  s = read(reordered);
  EXPECT_THAT(s.message(), HasSubstr("concepts: must be the 2 concepts of task sort-cups in the task's order"));
  TaskVocabulary other = SortCups();
  other.concepts[1] = "lid_on";
  s = read(other);
  EXPECT_THAT(s.message(), HasSubstr("concepts[1]: unknown concept 'tray_visible' for task sort-cups"));
  // The lookup's own error comes back with its code, naming the file.
  s = ReadEpisodeDir(dir.string(), {.vocabulary = [](const std::string& t) -> absl::StatusOr<TaskVocabulary> {
                                      return absl::FailedPreconditionError(absl::StrCat("no task ", t));
                                    }})
          .status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("episode.json: task: no task sort-cups"));
}

TEST(EpisodeDir, SimulatorSectionsPassThroughAndFilesStayInside) {
  const fs::path dir = TempDir("sections");
  Recording rec = Recorded();
  rec.simulator["variation"] = {{"anything", 1.5}};
  rec.simulator["similarity_annotator"] = {{"id", "sim-clip"}};
  rec.storage = FrameStorage::kCropped;
  ASSERT_TRUE(WriteEpisodeDir(rec, dir.string()).ok());
  auto back = ReadEpisodeDir(dir.string(), {.load_frames = false});
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->simulator["variation"]["anything"], 1.5);
  EXPECT_EQ(back->simulator["similarity_annotator"]["id"], "sim-clip");
  EXPECT_TRUE(back->windows[0].images.empty());

  std::ifstream in(dir / "episode.json");
  Json j = Json::parse(in);
  const std::string source = (dir / "episode.json").string();
  for (const char* escape : {"../other/frames/000000.png", "/etc/hostname", ""}) {
    Json edited = j;
    edited["frames"][2]["file"] = escape;
    auto r = RecordingFromJson(edited, source);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << escape;
    EXPECT_THAT(r.status().message(), HasSubstr("frames[2]: file"));
    EXPECT_THAT(r.status().message(), HasSubstr("must be a path inside the episode directory"));
  }
  Json no_pixels = j;
  no_pixels["image"]["storage"] = "none";
  no_pixels["frames"][0].erase("file");
  EXPECT_TRUE(RecordingFromJson(no_pixels, source).ok());
  Json bad_split = j;
  bad_split["split"] = "validation";
  EXPECT_THAT(RecordingFromJson(bad_split, source).status().message(),
              HasSubstr("split: unknown split 'validation' (expected train or test)"));
}

TEST(EpisodeDir, AWriteWithMissingImagesIsRefused) {
  Recording rec = Recorded();
  rec.windows[1].images.pop_back();
  const absl::Status s = WriteEpisodeDir(rec, TempDir("missing").string());
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("window 1 (place(cup, tray)) has 1 images for 2 frames"));
}

}  // namespace
}  // namespace concepttree::recording
