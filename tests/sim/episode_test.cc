// Simulated annotators, in-memory episodes, the live Kitchen and the episode directory.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include <unistd.h>

#include "common/image/image.h"
#include "common/sim/annotator.h"
#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace concepttree::sim {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Json = nlohmann::json;

fs::path TempDir(const std::string& name) {
  // Every test case runs as its own process, in parallel with the others: the
  // process id keeps one case's directories away from another's.
  const fs::path p = fs::path(::testing::TempDir()) /
                     ("ct_sim_" + std::to_string(static_cast<long>(::getpid())) + "_" + name);
  fs::remove_all(p);
  return p;
}

TEST(AnnotatorTest, ErrorRatesMatchTheConfiguredRates) {
  const TaskSpec& t = GetTask("coffee");
  const SimulatedVlmAnnotator vlm(t, 123);
  const int m = t.num_concepts();
  constexpr int kQueries = 20000;
  ConceptTruth all_true{std::vector<uint8_t>(m, 1), std::vector<float>(m, 1.f)};
  ConceptTruth all_false{std::vector<uint8_t>(m, 0), std::vector<float>(m, 1.f)};
  std::vector<int> misses(m, 0), false_alarms(m, 0);
  for (int q = 0; q < kQueries; ++q) {
    const auto y1 = vlm.Label(all_true, 2 * q);
    const auto y0 = vlm.Label(all_false, 2 * q + 1);
    for (int k = 0; k < m; ++k) misses[k] += y1[k] == 0, false_alarms[k] += y0[k] == 1;
  }
  for (int k = 0; k < m; ++k) {
    const ConceptRates r = vlm.rates()[k];
    const double fn = static_cast<double>(misses[k]) / kQueries, fp = static_cast<double>(false_alarms[k]) / kQueries;
    // 5 standard errors plus a little.
    EXPECT_NEAR(fn, r.fn, 5 * std::sqrt(r.fn * (1 - r.fn) / kQueries) + 0.002) << t.concepts[k];
    EXPECT_NEAR(fp, r.fp, 5 * std::sqrt(r.fp * (1 - r.fp) / kQueries) + 0.002) << t.concepts[k];
  }
  // Subtle concepts err more than plain visibility.
  EXPECT_GT(vlm.rates()[t.ConceptIndex("cup_contains_dark_liquid")].fn, vlm.rates()[t.ConceptIndex("pot_visible")].fn);
  EXPECT_GT(vlm.rates()[t.ConceptIndex("gooseneck_kettle_tilted")].fn, 0.15);
  EXPECT_GT(vlm.rates()[t.ConceptIndex("coffee_powder_visible")].fn, 0.15);
}

TEST(AnnotatorTest, IfUncertainOutputZero) {
  const TaskSpec& t = GetTask("heat-bread");
  const SimulatedVlmAnnotator vlm(t, 9);
  const int k = t.ConceptIndex("bread_inside_microwave");
  ConceptTruth dim{std::vector<uint8_t>(t.num_concepts(), 1), std::vector<float>(t.num_concepts(), 0.3f)};
  int ones = 0;
  constexpr int kQueries = 20000;
  for (int q = 0; q < kQueries; ++q) ones += vlm.Label(dim, q)[k];
  const double expected = vlm.ProbabilityOne(k, true, 0.3f);
  EXPECT_NEAR(static_cast<double>(ones) / kQueries, expected, 0.015);
  EXPECT_LT(expected, vlm.ProbabilityOne(k, true, 1.f) - 0.3);
  // Deterministic per query key.
  EXPECT_EQ(vlm.Label(dim, 77), vlm.Label(dim, 77));
  const SimulatedVlmAnnotator perfect(t, 9, {.id = "x", .uncertain_miss = 0.6, .rate_scale = 0.0});
  EXPECT_EQ(perfect.Label(dim, 5), dim.value);
}

TEST(AnnotatorTest, SimilarityIsContinuousAndWeaklyTied) {
  const TaskSpec& t = GetTask("cola");
  const SimulatedSimilarityAnnotator clip(t, 4);
  EXPECT_THAT(clip.id(), HasSubstr("sim"));
  const int m = t.num_concepts();
  ConceptTruth yes{std::vector<uint8_t>(m, 1), std::vector<float>(m, 1.f)};
  ConceptTruth no{std::vector<uint8_t>(m, 0), std::vector<float>(m, 1.f)};
  double mean_yes = 0, mean_no = 0;
  int overlap = 0;
  for (int q = 0; q < 2000; ++q) {
    const auto a = clip.Score(yes, q), b = clip.Score(no, q + 100000);
    for (int k = 0; k < m; ++k) {
      mean_yes += a[k], mean_no += b[k];
      overlap += a[k] < b[k];
      EXPECT_GT(a[k], 0.f);
      EXPECT_LT(a[k], 1.f);
    }
  }
  mean_yes /= 2000.0 * m, mean_no /= 2000.0 * m;
  EXPECT_NEAR(mean_yes - mean_no, clip.options().signal, 0.005);
  EXPECT_GT(overlap, 2000 * m / 10);  // weak: often the false concept scores higher
}

TEST(EpisodeTest, GeneratesWindowsWithCopiedLabels) {
  auto ep = GenerateEpisode("cola", Split::kTrain, 1);
  ASSERT_TRUE(ep.ok()) << ep.status();
  const TaskSpec& t = GetTask("cola");
  ASSERT_EQ(static_cast<int>(ep->windows.size()), t.num_steps());
  EXPECT_EQ(ep->num_frames(), t.num_steps() * kWindowFrames);
  EXPECT_TRUE(ep->goal_reached);
  EXPECT_EQ(ep->frame_width, 256);
  ASSERT_TRUE(ep->annotator.has_value());
  EXPECT_EQ(ep->annotator->rates.size(), t.concepts.size());
  const SimulatedVlmAnnotator vlm(t, ep->annotator->seed);
  for (const SkillWindow& w : ep->windows) {
    EXPECT_EQ(w.first_frame, w.step * kWindowFrames);
    EXPECT_EQ(w.skill, t.expert_sequence[w.step]);
    ASSERT_EQ(static_cast<int>(w.frames.size()), kWindowFrames);
    ASSERT_EQ(static_cast<int>(w.labels.size()), kWindowFrames);
    ASSERT_EQ(static_cast<int>(w.truth.size()), kWindowFrames);
    ASSERT_EQ(static_cast<int>(w.similarity.size()), kWindowFrames);
    EXPECT_EQ(w.frames[0].cols, 256);
    EXPECT_EQ(w.frames[0].type(), CV_8UC3);
    for (int f = 1; f < kWindowFrames; ++f) EXPECT_EQ(w.labels[f], w.labels[0]);
    EXPECT_EQ(w.labels[0], vlm.Label(w.truth[0], static_cast<uint64_t>(w.first_frame)));
  }
  // Same seed, same episode.
  auto again = GenerateEpisode("cola", Split::kTrain, 1, {.frames = FrameStorage::kNone});
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->windows[3].labels, ep->windows[3].labels);
  EXPECT_EQ(again->windows[3].truth, ep->windows[3].truth);
  EXPECT_TRUE(again->windows[3].frames.empty());
}

TEST(EpisodeTest, FullFramesPreprocessToTheStoredCrops) {
  EpisodeOptions full_opt;
  full_opt.frames = FrameStorage::kFull;
  full_opt.skills = {"open(microwave)"};
  EpisodeOptions crop_opt = full_opt;
  crop_opt.frames = FrameStorage::kCropped;
  auto full = GenerateEpisode("heat-bread", Split::kTest, 2, full_opt);
  auto crop = GenerateEpisode("heat-bread", Split::kTest, 2, crop_opt);
  ASSERT_TRUE(full.ok() && crop.ok());
  ASSERT_EQ(full->windows[0].frames[0].cols, kFrameWidth);
  for (int f : {0, 30, 49}) {
    auto pre = image::Preprocess(full->windows[0].frames[f]);
    ASSERT_TRUE(pre.ok());
    EXPECT_EQ(cv::norm(pre->image, crop->windows[0].frames[f], cv::NORM_INF), 0.0) << f;
  }
}

TEST(EpisodeTest, BadSkillSequencesAreRefused) {
  auto ep = GenerateEpisode("fruits-snacks", Split::kTrain, 0, {.frames = FrameStorage::kNone, .skills = {"move(mango, fridge)"}});
  ASSERT_FALSE(ep.ok());
  EXPECT_EQ(ep.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(ep.status().message(), HasSubstr("step 1 of fruits-snacks"));
  EXPECT_EQ(GenerateEpisode("toast", Split::kTrain, 0).status().code(), absl::StatusCode::kNotFound);
}

TEST(KitchenTest, ExecutesAnySkillAndRefusesImpossibleOnes) {
  auto k = Kitchen::Create("heat-bread", Split::kTest, 3, {.frames = FrameStorage::kFull});
  ASSERT_TRUE(k.ok());
  Kitchen& kitchen = **k;
  const cv::Mat obs = kitchen.Observe();
  EXPECT_EQ(obs.cols, kFrameWidth);
  auto refused = kitchen.Execute("close(microwave)");
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(kitchen.steps_done(), 0);
  auto w = kitchen.Execute("open(microwave)");
  ASSERT_TRUE(w.ok()) << w.status();
  EXPECT_EQ(cv::norm(w->frames[0], obs, cv::NORM_INF), 0.0);  // frame 0 is the decision frame
  EXPECT_EQ(kitchen.steps_done(), 1);
  EXPECT_TRUE(kitchen.state().heat_bread().door_open);
  EXPECT_EQ(kitchen.Truth().value[0], 1);  // microwave_door_open
  kitchen.Reset();
  EXPECT_EQ(kitchen.steps_done(), 0);
  EXPECT_FALSE(kitchen.state().heat_bread().door_open);
}

// A short episode (two skills) for the directory tests.
Episode Short(FrameStorage storage = FrameStorage::kCropped) {
  EpisodeOptions opt;
  opt.frames = storage;
  opt.skills = {"open(fridge)", "move(mango, fridge)"};
  auto ep = GenerateEpisode("fruits-snacks", Split::kTest, 8, opt);
  EXPECT_TRUE(ep.ok()) << ep.status();
  return *ep;
}

TEST(EpisodeDirTest, RoundTrips) {
  const Episode ep = Short();
  const fs::path dir = TempDir("roundtrip");
  ASSERT_TRUE(WriteEpisodeDir(ep, dir.string()).ok());
  EXPECT_TRUE(fs::exists(dir / "episode.json"));
  EXPECT_TRUE(fs::exists(dir / "frames" / "000099.png"));
  auto back = ReadEpisodeDir(dir.string());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->task, ep.task);
  EXPECT_EQ(back->split, ep.split);
  EXPECT_EQ(back->seed, ep.seed);
  EXPECT_EQ(back->concepts, ep.concepts);
  EXPECT_EQ(back->storage, ep.storage);
  EXPECT_EQ(back->crop, ep.crop);
  EXPECT_EQ(back->num_frames(), ep.num_frames());
  EXPECT_TRUE(back->goal_reached == ep.goal_reached);
  ASSERT_TRUE(back->annotator.has_value());
  EXPECT_EQ(back->annotator->id, ep.annotator->id);
  EXPECT_NEAR(back->annotator->rates[3].fn, ep.annotator->rates[3].fn, 1e-9);
  ASSERT_TRUE(back->variation.has_value());
  EXPECT_NEAR(back->variation->lighting.gain, ep.variation->lighting.gain, 1e-3);
  EXPECT_EQ(back->variation->distractors.size(), ep.variation->distractors.size());
  ASSERT_TRUE(back->similarity.has_value());
  for (size_t w = 0; w < ep.windows.size(); ++w) {
    const SkillWindow& a = ep.windows[w];
    const SkillWindow& b = back->windows[w];
    EXPECT_EQ(a.skill, b.skill);
    EXPECT_EQ(a.first_frame, b.first_frame);
    EXPECT_EQ(a.labels, b.labels);
    ASSERT_EQ(a.truth.size(), b.truth.size());
    for (size_t f = 0; f < a.truth.size(); ++f) {
      EXPECT_EQ(a.truth[f].value, b.truth[f].value);
      EXPECT_NEAR(a.similarity[f][0], b.similarity[f][0], 1e-3);
    }
    ASSERT_EQ(b.frames.size(), a.frames.size());
    for (size_t f = 0; f < a.frames.size(); f += 7) EXPECT_EQ(cv::norm(a.frames[f], b.frames[f], cv::NORM_INF), 0.0);
  }
  // Metadata only.
  auto meta = ReadEpisodeDir(dir.string(), {.load_frames = false});
  ASSERT_TRUE(meta.ok());
  EXPECT_TRUE(meta->windows[0].frames.empty());
  EXPECT_EQ(meta->num_frames(), ep.num_frames());
}

TEST(EpisodeDirTest, FullFramesAndJpeg) {
  Episode ep = Short(FrameStorage::kFull);
  ep.windows.resize(1);
  ep.windows[0].frames.resize(3), ep.windows[0].labels.resize(3), ep.windows[0].truth.resize(3);
  ep.windows[0].similarity.resize(3), ep.windows[0].length = 3;
  const fs::path dir = TempDir("jpeg");
  ASSERT_TRUE(WriteEpisodeDir(ep, dir.string(), {.format = image::ImageFormat::kJpeg}).ok());
  EXPECT_TRUE(fs::exists(dir / "frames" / "000002.jpg"));
  auto back = ReadEpisodeDir(dir.string());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->frame_width, kFrameWidth);
  EXPECT_EQ(back->windows[0].frames[2].rows, kFrameHeight);
  EXPECT_LT(cv::norm(back->windows[0].frames[2], ep.windows[0].frames[2], cv::NORM_L1) / (kFrameWidth * kFrameHeight * 3), 3.0);
}

class CorruptEpisodeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    pristine_ = new fs::path(TempDir("pristine"));
    Episode ep = Short();
    ASSERT_TRUE(WriteEpisodeDir(ep, pristine_->string()).ok());
  }
  static void TearDownTestSuite() { delete pristine_; }

  // A fresh copy of the pristine directory with episode.json edited.
  fs::path Copy(const std::string& name, const std::function<void(Json&)>& edit = nullptr) {
    const fs::path dir = TempDir(name);
    fs::copy(*pristine_, dir, fs::copy_options::recursive);
    if (edit) {
      std::ifstream in(dir / "episode.json");
      Json j = Json::parse(in);
      edit(j);
      std::ofstream(dir / "episode.json", std::ios::trunc) << j.dump();
    }
    return dir;
  }
  static fs::path* pristine_;
};
fs::path* CorruptEpisodeTest::pristine_ = nullptr;

absl::Status ReadStatus(const fs::path& dir) { return ReadEpisodeDir(dir.string()).status(); }

TEST_F(CorruptEpisodeTest, MissingThings) {
  EXPECT_EQ(ReadStatus(TempDir("nowhere")).code(), absl::StatusCode::kNotFound);
  const fs::path no_json = Copy("no_json");
  fs::remove(no_json / "episode.json");
  const absl::Status s = ReadStatus(no_json);
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(s.message(), HasSubstr("has no episode.json"));
  const fs::path no_frame = Copy("no_frame");
  fs::remove(no_frame / FrameFileName(17));
  EXPECT_THAT(ReadStatus(no_frame).message(), HasSubstr("frames/000017.png is missing"));
}

TEST_F(CorruptEpisodeTest, BadJson) {
  const fs::path dir = Copy("bad_json");
  std::ofstream(dir / "episode.json", std::ios::trunc) << "{\"format\": \"concepttree-episode\", ";
  const absl::Status s = ReadStatus(dir);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("bad JSON"));
}

TEST_F(CorruptEpisodeTest, ContentErrorsNameTheProblem) {
  struct Case {
    const char* name;
    std::function<void(Json&)> edit;
    const char* message;
  };
  const Case cases[] = {
      {"frame_count", [](Json& j) { j["frames"].erase(j["frames"].size() - 1); }, "frame count mismatch: 99 frame entries"},
      {"unknown_task", [](Json& j) { j["task"] = "toast"; }, "unknown task 'toast'"},
      {"unknown_skill", [](Json& j) { j["skills"][1]["skill"] = "move(banana, fridge)"; }, "unknown skill 'move(banana, fridge)'"},
      {"unknown_concept", [](Json& j) { j["concepts"][2] = "round_purple_object_on_counter"; },
       "unknown concept 'round_purple_object_on_counter'"},
      {"concept_order", [](Json& j) { std::swap(j["concepts"][0], j["concepts"][1]); }, "in the task's order"},
      {"label_value", [](Json& j) { j["frames"][4]["labels"][0] = 2; }, "frames[4]: 'labels'[0] must be 0 or 1"},
      {"label_length", [](Json& j) { j["frames"][4]["labels"].erase(0); }, "'labels' has 16 values, the concept set has 17"},
      {"window_gap", [](Json& j) { j["skills"][1]["first_frame"] = 51; }, "first_frame is 51"},
      {"format", [](Json& j) { j["format"] = "something-else"; }, "expected \"concepttree-episode\""},
      {"version", [](Json& j) { j["version"] = 9; }, "version 9 is not supported"},
      {"split", [](Json& j) { j["split"] = "val"; }, "unknown split 'val'"},
      {"missing_field", [](Json& j) { j.erase("skills"); }, "missing field 'skills'"},
  };
  for (const Case& c : cases) {
    const absl::Status s = ReadStatus(Copy(c.name, c.edit));
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.name << ": " << s;
    EXPECT_THAT(s.message(), HasSubstr(c.message)) << c.name;
    EXPECT_THAT(s.message(), HasSubstr("episode.json")) << c.name;
  }
}

TEST_F(CorruptEpisodeTest, WrongImageSize) {
  const fs::path dir = Copy("image_size");
  const cv::Mat small(8, 8, CV_8UC3, cv::Scalar(1, 2, 3));
  auto png = image::EncodeImage(small);
  ASSERT_TRUE(png.ok());
  ASSERT_TRUE(util::WriteFile((dir / FrameFileName(3)).string(), *png).ok());
  EXPECT_THAT(ReadStatus(dir).message(), HasSubstr("image is 8x8, episode.json declares 256x256"));
}

}  // namespace
}  // namespace concepttree::sim
