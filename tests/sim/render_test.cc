// The side-camera renderer: size, determinism, differences between steps and splits, the
// fast centre-square path (its cost: bench/perception_bench.cc).
#include <cstdio>
#include <vector>

#include "common/image/image.h"
#include "common/sim/episode.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "gtest/gtest.h"
#include <opencv2/core.hpp>

namespace concepttree::sim {
namespace {

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2]) / 3.0;
}

State After(const TaskSpec& t, int steps) {
  State s = State::Initial(t.task_id);
  for (int k = 0; k < steps; ++k) s = *s.Apply(t.expert_sequence[k]);
  return s;
}

TEST(RenderTest, FrameIs1280x720RgbAndDeterministic) {
  for (const TaskSpec& t : AllTasks()) {
    const Variation v = SampleVariation(t.task_id, Split::kTrain, 11);
    const SceneModel model(t.task_id, v);
    const Renderer a(model.layout(), model.variation());
    const Renderer b(model.layout(), model.variation());
    const ScenePose p = model.RestPose(State::Initial(t.task_id));
    const cv::Mat fa = a.Render(p, 7), fb = b.Render(p, 7);
    ASSERT_EQ(fa.cols, kFrameWidth);
    ASSERT_EQ(fa.rows, kFrameHeight);
    ASSERT_EQ(fa.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(fa, fb, cv::NORM_INF), 0.0) << t.id;
    // Another frame key: other sensor noise, same scene.
    const cv::Mat fc = a.Render(p, 8);
    EXPECT_GT(cv::norm(fa, fc, cv::NORM_INF), 0.0);
    EXPECT_LT(MeanAbsDiff(fa, fc), 8.0);
  }
}

TEST(RenderTest, StepsAndSplitsLookDifferent) {
  for (const TaskSpec& t : AllTasks()) {
    const SceneModel model(t.task_id, NeutralVariation(t.task_id));
    const Renderer r(model.layout(), model.variation());
    for (int k = 0; k < t.num_steps(); ++k) {
      const cv::Mat a = r.Render(model.RestPose(After(t, k)), 0);
      const cv::Mat b = r.Render(model.RestPose(After(t, k + 1)), 0);
      // Each skill changes something visible (Heat-Bread's set(switch) only the display).
      EXPECT_GT(cv::norm(a, b, cv::NORM_L1), 0.0) << t.id << " step " << k + 1;
    }
    const State s0 = State::Initial(t.task_id);
    const SceneModel train(t.task_id, SampleVariation(t.task_id, Split::kTrain, 3));
    const SceneModel test(t.task_id, SampleVariation(t.task_id, Split::kTest, 3));
    const cv::Mat ftrain = Renderer(train.layout(), train.variation()).Render(train.RestPose(s0), 0);
    const cv::Mat ftest = Renderer(test.layout(), test.variation()).Render(test.RestPose(s0), 0);
    EXPECT_GT(MeanAbsDiff(ftrain, ftest), 3.0) << t.id;
  }
}

TEST(RenderTest, HeatBreadDisplayIsASmallCue) {
  const TaskSpec& t = GetTask("heat-bread");
  const SceneModel model(t.task_id, NeutralVariation(t.task_id));
  const Renderer r(model.layout(), model.variation());
  const cv::Mat s4 = r.Render(model.RestPose(After(t, 3)), 0);
  const cv::Mat s5 = r.Render(model.RestPose(After(t, 4)), 0);
  cv::Mat diff;
  cv::absdiff(s4, s5, diff);
  cv::Mat grey;
  cv::extractChannel(diff, grey, 1);
  const int changed = cv::countNonZero(grey > 20);
  EXPECT_GT(changed, 20);
  EXPECT_LT(changed, 1500) << "steps 4 and 5 should differ only in the microwave display";
}

TEST(RenderTest, CentreSquareMatchesTheFullFrame) {
  for (const TaskSpec& t : AllTasks()) {
    const SceneModel model(t.task_id, SampleVariation(t.task_id, Split::kTest, 2));
    const Renderer r(model.layout(), model.variation());
    const State s = State::Initial(t.task_id);
    const State n = *s.Apply(t.expert_sequence[0]);
    for (int f : {0, 25}) {
      const ScenePose p = model.WindowPose(s, t.expert_sequence[0], n, f);
      const cv::Mat full = r.Render(p, 100 + f);
      const cv::Mat square = r.RenderCentreSquare(p, 100 + f);
      ASSERT_EQ(square.cols, kFrameHeight);
      EXPECT_EQ(cv::norm(square, full(cv::Rect(kCropX0, 0, kFrameHeight, kFrameHeight)), cv::NORM_INF), 0.0) << t.id;
      auto pre = image::Preprocess(full);
      ASSERT_TRUE(pre.ok());
      auto fast = PreprocessSquare(square);
      ASSERT_TRUE(fast.ok());
      EXPECT_EQ(cv::norm(pre->image, *fast, cv::NORM_INF), 0.0);
      EXPECT_EQ(cv::norm(pre->image, r.RenderModelInput(p, 100 + f), cv::NORM_INF), 0.0);
    }
  }
}

}  // namespace
}  // namespace concepttree::sim
