// Episode import: directories written by the simulator's own writer (sim::WriteEpisodeDir),
// small enough to build by hand, then imported into a store that holds the task, and
// corrupted in the ways that matter.
#include <filesystem>
#include <fstream>

#include "common/image/image.h"
#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/sim/task.h"
#include "common/store/store.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/store/sim_episode_util.h"
#include "tests/store/store_test_util.h"

namespace concepttree::store {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using Json = nlohmann::json;

using testing::kPerWindow;
using testing::kSide;
using testing::SmallEpisode;
using testing::TaskConceptSet;
using testing::TaskSkillLibrary;
using testing::WriteSmallEpisode;

// What `ctree store init-task` stores: the task's concept set and skill library.
void StoreTask(Store& store, const std::string& task) {
  ASSERT_TRUE(store.PutConceptSet(TaskConceptSet(task)).ok());
  ASSERT_TRUE(store.PutSkillLibrary(TaskSkillLibrary(task)).ok());
}

void Write(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

std::string Read(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class EpisodeImportTest : public ::testing::TestWithParam<bool> {
 protected:
  void SetUp() override {
    StoreOptions opt;
    if (GetParam()) opt.database.path = dir_.file("store.db");
    auto s = Store::Open(opt);
    ASSERT_TRUE(s.ok()) << s.status();
    store_ = *std::move(s);
    StoreTask(*store_, "fruits-snacks");
  }

  int FrameFiles() const {
    if (store_->frames_dir().empty()) return 0;
    int n = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(store_->frames_dir())) n += e.is_regular_file();
    return n;
  }

  // Nothing of a failed import remains: no episode, frame row or image file, no other task.
  void ExpectEmpty() {
    EXPECT_THAT(*store_->ListTasks(), ElementsAre("fruits-snacks"));
    EXPECT_TRUE(store_->ListEpisodes("", "")->empty());
    EXPECT_EQ(store_->GetFrame(1).status().code(), absl::StatusCode::kNotFound);
    EXPECT_EQ(FrameFiles(), 0);
  }

  testing::TempDir dir_;
  std::unique_ptr<Store> store_;
};

INSTANTIATE_TEST_SUITE_P(MemoryAndFile, EpisodeImportTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "File" : "Memory"; });

// Long by design: one scenario in order, each step asserted where it happens.
TEST_P(EpisodeImportTest, ImportsEpisodeFramesLabelsAndTruth) {
  const sim::TaskSpec& spec = sim::GetTask("fruits-snacks");
  const auto ep_dir = dir_.path() / "episodes" / "train_000";
  WriteSmallEpisode(ep_dir);
  auto ep = store_->ImportEpisodeDir(ep_dir.string(), "", "panda-1");
  ASSERT_TRUE(ep.ok()) << ep.status();
  EXPECT_EQ(ep->episode_id(), "fruits-snacks-train_000");  // derived from task and directory
  EXPECT_EQ(ep->task(), "fruits-snacks");
  EXPECT_EQ(ep->split(), "train");
  EXPECT_EQ(ep->seed(), 42u);
  EXPECT_EQ(ep->robot_id(), "panda-1");
  EXPECT_THAT(ep->provenance(), HasSubstr("\"note\":\"store test\""));
  EXPECT_THAT(ep->provenance(), HasSubstr("\"imported_from\""));
  EXPECT_EQ(ep->num_frames(), 2 * kPerWindow);
  ASSERT_EQ(ep->steps_size(), 2);
  EXPECT_EQ(ep->steps(1).skill(), spec.expert_sequence[1]);
  EXPECT_EQ(ep->steps(1).num_frames(), kPerWindow);

  const FrameQuery req{.episode_id = ep->episode_id(), .with_images = true};
  std::vector<v1::Frame> frames;
  ASSERT_TRUE(store_->ListFrames(req, [&](const v1::Frame& f) {
                frames.push_back(f);
                return absl::OkStatus();
              }).ok());
  ASSERT_EQ(frames.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(frames[i].sequence(), i);
    EXPECT_EQ(frames[i].step(), i / kPerWindow);
    EXPECT_EQ(frames[i].window_index(), i % kPerWindow);
    EXPECT_EQ(frames[i].width(), kSide);
    EXPECT_EQ(frames[i].height(), kSide);
    EXPECT_EQ(frames[i].crop().x(), 280);
    EXPECT_EQ(frames[i].crop().side(), 720);
    EXPECT_EQ(frames[i].crop().output_size(), kSide);
    EXPECT_EQ(frames[i].robot_id(), "panda-1");
    EXPECT_EQ(frames[i].encoding(), v1::IMAGE_ENCODING_PNG);
    // The file's bytes, kept as they are (not re-encoded).
    EXPECT_EQ(frames[i].image(), Read(ep_dir / sim::FrameFileName(i)));
  }
  EXPECT_EQ(FrameFiles(), GetParam() ? 6 : 0);

  const size_t m = spec.concepts.size();
  // Simulated VLM labels: annotator "sim-vlm" (the trainer's default), model = the
  // simulator's versioned annotator id.
  auto vlm = store_->ListLabels(ep->episode_id(), "sim-vlm");
  ASSERT_TRUE(vlm.ok());
  ASSERT_EQ(vlm->size(), 6 * m);
  int copied = 0;
  for (const v1::Label& l : *vlm) {
    EXPECT_EQ(l.model(), "sim-vlm-v1");
    copied += l.copied_from_window_start();
    if (l.concept_name() == spec.concepts[0]) {
      EXPECT_EQ(l.value(), l.frame_id() > kPerWindow ? 1 : 0);  // frame ids start at 1
    }
  }
  EXPECT_EQ(copied, static_cast<int>(4 * m));  // frames 1, 2, 4, 5 carry copies
  auto truth = store_->ListLabels(ep->episode_id(), "ground-truth");
  ASSERT_TRUE(truth.ok());
  ASSERT_EQ(truth->size(), 6 * m);
  for (const v1::Label& l : *truth) {
    EXPECT_FALSE(l.copied_from_window_start());
    if (l.concept_name() == spec.concepts[1]) {
      EXPECT_EQ(l.value(), l.frame_id() >= 3 ? 1 : 0);  // frame index >= 2
    }
  }

  // The same directory again under the same id: refused, nothing added.
  auto again = store_->ImportEpisodeDir(ep_dir.string(), "", "panda-1");
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->ListEpisodes("", "")->size(), 1u);
  // Under another id it is a second episode; identical images share their files.
  auto second = store_->ImportEpisodeDir(ep_dir.string(), "copy", "");
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->episode_id(), "copy");
  EXPECT_EQ(store_->ListEpisodes("fruits-snacks", "train")->size(), 2u);
  EXPECT_EQ(FrameFiles(), GetParam() ? 6 : 0);
  EXPECT_EQ(store_->ListConceptSets("fruits-snacks")->size(), 1u);
}

// A real simulated episode (rendered, annotated) of two skills, as `ctree sim record` writes
// it, into a store on a file. (Rendering takes a moment: run once, not per parameter.)
TEST(EpisodeImportRendered, ImportsARenderedSimulatedEpisode) {
  testing::TempDir tmp;
  StoreOptions so;
  so.database.path = tmp.file("store.db");
  auto opened = Store::Open(so);
  ASSERT_TRUE(opened.ok()) << opened.status();
  std::unique_ptr<Store> store = *std::move(opened);
  StoreTask(*store, "heat-bread");
  const sim::TaskSpec& spec = sim::GetTask("heat-bread");
  sim::EpisodeOptions opt;
  opt.skills = {spec.expert_sequence[0], spec.expert_sequence[1]};
  auto ep = sim::GenerateEpisode("heat-bread", sim::Split::kTest, 5, opt);
  ASSERT_TRUE(ep.ok()) << ep.status();
  const auto ep_dir = tmp.path() / "heat-bread-test-0005";
  ASSERT_TRUE(sim::WriteEpisodeDir(*ep, ep_dir.string()).ok());
  auto got = store->ImportEpisodeDir(ep_dir.string(), "", "panda-sim");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->episode_id(), "heat-bread-test-0005");
  EXPECT_EQ(got->split(), "test");
  EXPECT_EQ(got->num_frames(), ep->num_frames());
  auto labels = store->ListLabels(got->episode_id(), "sim-vlm");
  ASSERT_TRUE(labels.ok());
  EXPECT_EQ(labels->size(), static_cast<size_t>(ep->num_frames()) * spec.concepts.size());
  const FrameQuery req{.episode_id = got->episode_id(), .with_images = true, .decision_frames_only = true};
  int decision_frames = 0;
  ASSERT_TRUE(store->ListFrames(req, [&](const v1::Frame& f) {
                EXPECT_EQ(f.width(), 256);
                EXPECT_EQ(f.image(), Read(ep_dir / sim::FrameFileName(static_cast<int>(f.sequence()))));
                ++decision_frames;
                return absl::OkStatus();
              }).ok());
  EXPECT_EQ(decision_frames, 2);
}

// The store checks an episode against its own record of the task, not against the simulator's
// catalogue: the task must be stored first, and the episode's concepts are its concept set's.
TEST(EpisodeImportTask, TheTaskMustBeStoredFirst) {
  testing::TempDir tmp;
  auto opened = Store::Open({});
  ASSERT_TRUE(opened.ok()) << opened.status();
  Store& store = **opened;
  const auto ep_dir = tmp.path() / "ep";
  WriteSmallEpisode(ep_dir);
  auto r = store.ImportEpisodeDir(ep_dir.string(), "e", "");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_THAT(r.status().message(), HasSubstr("no concept set for task 'fruits-snacks'"));
  EXPECT_THAT(r.status().message(), HasSubstr("ctree store init-task --task fruits-snacks"));
  EXPECT_THAT(r.status().message(), HasSubstr("episode.json"));

  // A concept set alone is not enough: the windows' skills are checked against the library.
  v1::ConceptSet reordered = TaskConceptSet("fruits-snacks");
  reordered.set_frozen(false);
  std::swap(*reordered.mutable_concepts(0), *reordered.mutable_concepts(1));
  ASSERT_TRUE(store.PutConceptSet(reordered).ok());
  r = store.ImportEpisodeDir(ep_dir.string(), "e", "");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_THAT(r.status().message(), HasSubstr("no skill library for task 'fruits-snacks'"));

  // The stored set's order is the label order: an episode in another order is refused.
  ASSERT_TRUE(store.PutSkillLibrary(TaskSkillLibrary("fruits-snacks")).ok());
  r = store.ImportEpisodeDir(ep_dir.string(), "e", "");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
  EXPECT_THAT(r.status().message(), HasSubstr("concepts: must be the 17 concepts of task fruits-snacks in the task's order"));
  EXPECT_TRUE(store.ListEpisodes("", "")->empty());

  // The latest version in the episode's order: imported.
  ASSERT_TRUE(store.PutConceptSet(TaskConceptSet("fruits-snacks")).ok());
  r = store.ImportEpisodeDir(ep_dir.string(), "e", "");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->num_frames(), 2 * kPerWindow);
}

TEST_P(EpisodeImportTest, MissingFrameFileIsNotFoundAndLeavesNothing) {
  const auto ep_dir = dir_.path() / "ep";
  WriteSmallEpisode(ep_dir);
  std::filesystem::remove(ep_dir / sim::FrameFileName(5));
  auto r = store_->ImportEpisodeDir(ep_dir.string(), "e", "");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(r.status().message(), HasSubstr("000005.png"));
  ExpectEmpty();
}

// Fails in the middle of the transaction, after five image files were written.
TEST_P(EpisodeImportTest, CorruptLastImageRollsBackRowsAndFiles) {
  const auto ep_dir = dir_.path() / "ep";
  WriteSmallEpisode(ep_dir);
  Write(ep_dir / sim::FrameFileName(5), "not a png at all");
  auto r = store_->ImportEpisodeDir(ep_dir.string(), "e", "");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("000005.png"));
  EXPECT_THAT(r.status().message(), HasSubstr("PNG signature"));
  ExpectEmpty();
}

TEST_P(EpisodeImportTest, ImageOfTheWrongSizeIsRefused) {
  const auto ep_dir = dir_.path() / "ep";
  WriteSmallEpisode(ep_dir);
  auto png = image::EncodeImage(cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)));
  ASSERT_TRUE(png.ok());
  Write(ep_dir / sim::FrameFileName(3), *png);
  auto r = store_->ImportEpisodeDir(ep_dir.string(), "e", "");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("image is 8x8, episode.json declares 16x16"));
  ExpectEmpty();
}

TEST_P(EpisodeImportTest, MalformedManifestsFailWithTheFileAndLeaveNothing) {
  const auto ep_dir = dir_.path() / "ep";
  WriteSmallEpisode(ep_dir);
  const std::string manifest = (ep_dir / "episode.json").string();
  const Json good = Json::parse(Read(manifest));
  struct Case {
    std::string name;
    std::function<std::string(Json)> edit;  // returns the episode.json text
    std::string message;
  };
  const std::vector<Case> cases = {
      {"bad json", [](Json) { return std::string("{\"format\": \"concepttree-episode\", "); }, "bad JSON"},
      {"frame count mismatch",
       [](Json j) {
         j["frames"].erase(5);
         return j.dump();
       },
       "frame count mismatch"},
      {"label value",
       [](Json j) {
         j["frames"][2]["labels"][0] = 2;
         return j.dump();
       },
       "must be 0 or 1"},
      {"unknown skill",
       [](Json j) {
         j["skills"][1]["skill"] = "fly(away)";
         return j.dump();
       },
       "unknown skill"},
      {"escaping file",
       [](Json j) {
         j["frames"][0]["file"] = "../ep/frames/000001.png";
         return j.dump();
       },
       "must be a path inside the episode directory"},
      {"no pixels",
       [](Json j) {
         j["image"]["storage"] = "none";
         return j.dump();
       },
       "image.storage is \"none\""},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Write(manifest, c.edit(good));
    auto r = store_->ImportEpisodeDir(ep_dir.string(), "e", "");
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_THAT(r.status().message(), HasSubstr(manifest));
    EXPECT_THAT(r.status().message(), HasSubstr(c.message));
    ExpectEmpty();
  }
  std::filesystem::remove(manifest);
  EXPECT_EQ(store_->ImportEpisodeDir(ep_dir.string(), "e", "").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->ImportEpisodeDir((dir_.path() / "nope").string(), "e", "").status().code(),
            absl::StatusCode::kNotFound);
  ExpectEmpty();
}

}  // namespace
}  // namespace concepttree::store
