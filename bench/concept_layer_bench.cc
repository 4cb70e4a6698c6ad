// Concept-layer training cost at the pretrained path's size (17,920-d pyramid features,
// 1,750 training frames, 12 concepts, batch 512): one Adam step, and 1,000 of them.
#include <random>

#include "Eigen/Dense"
#include "benchmark/benchmark.h"
#include "common/concept/trainer.h"

namespace {

using concepttree::concept_layer::Train;
using concepttree::concept_layer::TrainOptions;

struct Data {
  Eigen::MatrixXd H, Y;
  std::vector<int> skills;
};

Data MakeData(int n, int d, int m, int k) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Data data;
  data.H = Eigen::MatrixXd::NullaryExpr(n, d, [&] { return u(rng) < 0.7 ? 0.0 : 3.0 * u(rng); });
  data.Y = Eigen::MatrixXd::NullaryExpr(n, m, [&] { return u(rng) < 0.5 ? 0.0 : 1.0; });
  for (int i = 0; i < n; ++i) data.skills.push_back(static_cast<int>(rng() % k));
  return data;
}

void BM_ConceptLayerTrain(benchmark::State& state) {
  const Data data = MakeData(1750, static_cast<int>(state.range(0)), 12, 7);
  TrainOptions opt;
  opt.steps = static_cast<int>(state.range(1));
  opt.weight_decay = 0.1;
  for (auto _ : state) {
    auto r = Train(data.H, data.Y, data.skills, opt);
    benchmark::DoNotOptimize(r);
  }
  state.counters["steps"] = static_cast<double>(opt.steps);
}
BENCHMARK(BM_ConceptLayerTrain)->Args({17920, 50})->Args({17920, 250})->Args({1280, 200})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
