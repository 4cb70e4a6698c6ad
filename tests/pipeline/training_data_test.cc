// The trainer's data assembly from stored frames, labels and features (pipeline::AssembleEpisode,
// AddLabels) and its validation split.
#include "common/pipeline/training_data.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::pipeline {
namespace {

using ::testing::HasSubstr;

const std::vector<std::string> kNames = {"door_open", "bread_inside"};

v1::Episode TwoSteps() {
  v1::Episode e;
  e.set_episode_id("ep-1");
  e.add_steps()->set_skill("open(microwave)");
  e.add_steps()->set_skill("move(bread, microwave)");
  return e;
}

v1::Frame StoredFrame(int64_t id, int step, int window_index) {
  v1::Frame f;
  f.set_frame_id(id);
  f.set_step(step);
  f.set_window_index(window_index);
  return f;
}

v1::Label StoredLabel(int64_t frame, const std::string& concept_name, double value) {
  v1::Label l;
  l.set_frame_id(frame);
  l.set_concept_name(concept_name);
  l.set_value(value);
  return l;
}

// Frames 10, 11 (step 0, stored out of window order) and 20 (step 1); features [id, -id];
// labels door_open = step, bread_inside = 0, and one label of a concept outside the set.
struct Stored {
  v1::Episode info = TwoSteps();
  std::vector<v1::Frame> frames = {StoredFrame(11, 0, 1), StoredFrame(20, 1, 0), StoredFrame(10, 0, 0)};
  FrameFeatures features;
  FrameLabels labels;
  Stored() {
    for (const auto& f : frames) features[f.frame_id()] = {static_cast<float>(f.frame_id()), -static_cast<float>(f.frame_id())};
    std::vector<v1::Label> ls;
    for (const auto& f : frames) {
      ls.push_back(StoredLabel(f.frame_id(), "door_open", f.step()));
      ls.push_back(StoredLabel(f.frame_id(), "bread_inside", 0));
      ls.push_back(StoredLabel(f.frame_id(), "not_in_the_set", 1));
    }
    AddLabels(ls, kNames, &labels);
  }
};

TEST(TrainingData, WindowsInStepOrderFramesInWindowOrder) {
  Stored s;
  ASSERT_EQ(s.labels.size(), 3u);
  EXPECT_EQ(s.labels[10], (std::vector<double>{0, 0}));
  absl::StatusOr<EpisodeData> ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
  ASSERT_TRUE(ed.ok()) << ed.status();
  EXPECT_EQ(ed->episode_id, "ep-1");
  ASSERT_EQ(ed->windows.size(), 2u);
  EXPECT_EQ(ed->windows[0].skill, "open(microwave)");
  EXPECT_EQ(ed->windows[1].skill, "move(bread, microwave)");
  ASSERT_EQ(ed->windows[0].features.rows(), 2);
  EXPECT_EQ(ed->windows[0].features(0, 0), 10);  // window index 0 first
  EXPECT_EQ(ed->windows[0].features(1, 1), -11);
  EXPECT_EQ(ed->windows[1].labels(0, 0), 1);
  EXPECT_EQ(ed->windows[1].labels(0, 1), 0);
}

TEST(TrainingData, MissingOrMisfitPiecesNameTheFrame) {
  {
    Stored s;
    s.features.erase(20);
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_EQ(ed.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_THAT(ed.status().message(), HasSubstr("frame 20 of episode 'ep-1' has no features"));
  }
  {
    Stored s;  // a cached vector of another encoder dimension must not be read past its end
    s.features[11] = {1.0f};
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_THAT(ed.status().message(), HasSubstr("frame 11 of episode 'ep-1' has 1-d features where the encoder gives 2-d"));
  }
  {
    Stored s;
    s.labels.erase(10);
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_THAT(ed.status().message(), HasSubstr("frame 10 of episode 'ep-1' has no labels from annotator 'vlm'"));
  }
  {
    Stored s;
    s.labels[20][1] = -1;
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_THAT(ed.status().message(), HasSubstr("has no label for 'bread_inside'"));
  }
  {
    Stored s;
    s.frames.push_back(StoredFrame(30, 5, 0));
    s.features[30] = {0, 0};
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_EQ(ed.status().code(), absl::StatusCode::kDataLoss);
    EXPECT_THAT(ed.status().message(), HasSubstr("a frame of step 5 but the episode has 2 steps"));
  }
  {
    Stored s;
    v1::Frame loose;
    loose.set_frame_id(40);
    s.frames.push_back(loose);
    auto ed = AssembleEpisode(s.info, s.frames, s.features, s.labels, kNames, 2, "vlm");
    EXPECT_THAT(ed.status().message(), HasSubstr("a frame outside any skill window"));
  }
}

TEST(TrainingData, ValidationSplitTakesTheLastEpisodes) {
  EXPECT_EQ(ValidationEpisodeCount(5, 0.2), 1u);
  EXPECT_EQ(ValidationEpisodeCount(10, 0.25), 2u);
  EXPECT_EQ(ValidationEpisodeCount(3, 0.01), 1u);  // at least one when asked for
  EXPECT_EQ(ValidationEpisodeCount(1, 0.5), 0u);   // one episode trains
  EXPECT_EQ(ValidationEpisodeCount(5, 0), 0u);
}

}  // namespace
}  // namespace concepttree::pipeline
