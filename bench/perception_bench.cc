// Per-frame costs of the perception path on the simulated kitchen: rendering a 1280x720 side
// camera frame and preprocessing it to the 256x256 model input, the renderer's direct 256x256
// path, the classic encoder, and generating whole episodes.
#include "benchmark/benchmark.h"
#include "common/encoder/classic_encoder.h"
#include "common/image/image.h"
#include "common/sim/episode.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"

namespace {

using namespace concepttree;

struct CoffeeWindow {
  sim::SceneModel model;
  sim::Renderer renderer;
  std::vector<sim::ScenePose> poses;
  CoffeeWindow()
      : model(sim::GetTask("coffee").task_id, sim::SampleVariation(sim::GetTask("coffee").task_id, sim::Split::kTest, 1)),
        renderer(model.layout(), model.variation()) {
    const sim::TaskSpec& t = sim::GetTask("coffee");
    const sim::State s = sim::State::Initial(t.task_id);
    const sim::State n = *s.Apply(t.expert_sequence[0]);
    for (int f = 0; f < sim::kWindowFrames; ++f) poses.push_back(model.WindowPose(s, t.expert_sequence[0], n, f));
  }
};

void BM_RenderAndPreprocessFrame(benchmark::State& state) {
  const CoffeeWindow w;
  int f = 0;
  for (auto _ : state) {
    auto pre = image::Preprocess(w.renderer.Render(w.poses[f % w.poses.size()], f));
    benchmark::DoNotOptimize(pre);
    ++f;
  }
}
BENCHMARK(BM_RenderAndPreprocessFrame)->Unit(benchmark::kMillisecond);

void BM_RenderModelInput(benchmark::State& state) {
  const CoffeeWindow w;
  int f = 0;
  for (auto _ : state) {
    cv::Mat m = w.renderer.RenderModelInput(w.poses[f % w.poses.size()], f);
    benchmark::DoNotOptimize(m.data);
    ++f;
  }
}
BENCHMARK(BM_RenderModelInput)->Unit(benchmark::kMillisecond);

void BM_ClassicEncoder(benchmark::State& state) {
  const CoffeeWindow w;
  const cv::Mat frame = w.renderer.RenderModelInput(w.poses[0], 0);
  encoder::ClassicEncoder enc;
  for (auto _ : state) {
    auto h = enc.Encode(frame);
    benchmark::DoNotOptimize(h);
  }
}
BENCHMARK(BM_ClassicEncoder)->Unit(benchmark::kMillisecond);

// One Coffee training episode in memory (11 skills x 50 frames, 256x256).
void BM_GenerateCoffeeEpisode(benchmark::State& state) {
  uint64_t seed = 0;
  for (auto _ : state) {
    auto ep = sim::GenerateEpisode("coffee", sim::Split::kTrain, seed++);
    if (!ep.ok()) state.SkipWithError(ep.status().ToString().c_str());
    benchmark::DoNotOptimize(ep);
  }
}
BENCHMARK(BM_GenerateCoffeeEpisode)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
