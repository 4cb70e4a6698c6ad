// Concept-layer training (paper Sec. 3.3: Adam, batch 512, 1000 steps) at the two sizes the
// project trains: the paper's scale on the classic encoder (Coffee: N = 2750, d = 512, M = 20,
// K = 8) and the pretrained path's 17,920-d pyramid features (Heat-Bread: N = 1750, M = 11).
// The printed `isa` counter is 1 where the AVX2 + FMA kernels ran, 0 for the portable ones.
#include <cstring>
#include <random>

#include "Eigen/Dense"
#include "benchmark/benchmark.h"
#include "common/concept/dense_kernels.h"
#include "common/concept/trainer.h"

namespace {

using concepttree::concept_layer::Train;
using concepttree::concept_layer::TrainOptions;

struct Data {
  Eigen::MatrixXd H, Y;
  std::vector<int> skills;
};

// Non-negative, mostly zero features as after a ReLU; random 0/1 labels and skills.
Data MakeData(int n, int d, int m, int k) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Data data;
  data.H = Eigen::MatrixXd::NullaryExpr(n, d, [&] { return u(rng) < 0.7 ? 0.0 : 3.0 * u(rng); });
  data.Y = Eigen::MatrixXd::NullaryExpr(n, m, [&] { return u(rng) < 0.5 ? 0.0 : 1.0; });
  for (int i = 0; i < n; ++i) data.skills.push_back(static_cast<int>(rng() % k));
  return data;
}

// Args: N, d, M, K, steps.
void BM_ConceptLayerTrain(benchmark::State& state) {
  const Data data = MakeData(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                             static_cast<int>(state.range(2)), static_cast<int>(state.range(3)));
  TrainOptions opt;
  opt.steps = static_cast<int>(state.range(4));
  opt.lambda = 0.5;
  double loop_seconds = 0;
  for (auto _ : state) {
    auto r = Train(data.H, data.Y, data.skills, opt);
    if (!r.ok()) state.SkipWithError(r.status().ToString().c_str());
    loop_seconds = r.ok() ? r->seconds : 0;
    benchmark::DoNotOptimize(r);
  }
  state.counters["ms_per_step"] = 1000.0 * loop_seconds / opt.steps;
  state.counters["isa"] = std::strcmp(concepttree::concept_layer::kernels::KernelIsa(), "avx2+fma") == 0;
}
BENCHMARK(BM_ConceptLayerTrain)
    ->Args({2750, 512, 20, 8, 1000})
    ->Args({1750, 17920, 11, 5, 100})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
