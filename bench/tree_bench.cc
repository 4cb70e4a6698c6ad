// Tree fit / predict on history-expanded data of realistic size (100k rows x 40
// features, 11 skills), the same file scikit-learn is timed on by tree_bench_data.py.
//
//   /usr/bin/python3 bench/tree_bench_data.py --out /tmp/treebench
//   CT_TREE_BENCH_DATA=/tmp/treebench build/bin/tree_bench
//
// Before timing it checks that our tree is identical to sklearn's (export_text of the
// whole tree), and prints the ratio to sklearn's fit time from the same data folder.
#include <benchmark/benchmark.h>

#include <bit>

#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "common/tree/export.h"
#include "common/tree/tree_learner.h"
#include "common/util/csv.h"
#include "nlohmann/json.hpp"

namespace ct = concepttree;

namespace {

std::string DataDir() {
  const char* d = std::getenv("CT_TREE_BENCH_DATA");
  return d ? d : "/tmp/treebench";
}

const ct::tree::TrainingSet& Data() {
  static ct::tree::TrainingSet* data = [] {
    auto* t = new ct::tree::TrainingSet;
    auto csv = ct::util::ReadCsvFile(DataDir() + "/train.csv");
    if (!csv.ok()) {
      std::cerr << csv.status() << "\nrun: /usr/bin/python3 bench/tree_bench_data.py --out " << DataDir() << "\n";
      std::exit(2);
    }
    const int label = csv->ColumnIndex("label");
    for (int f = 0; f < static_cast<int>(csv->header.size()); ++f)
      if (f != label) t->feature_names.push_back(csv->header[f]);
    t->values.reserve(csv->rows.size() * t->feature_names.size());
    for (size_t r = 0; r < csv->rows.size(); ++r) {
      for (int f = 0; f < static_cast<int>(csv->header.size()); ++f)
        if (f != label) t->values.push_back(*ct::util::ParseCsvNumber(*csv, r, f));
      t->labels.push_back(csv->rows[r][label]);
    }
    return t;
  }();
  return *data;
}

ct::tree::TreeOptions Options() {
  ct::tree::TreeOptions o;  // entropy, balanced, depth 7, seed 0: the paper's settings
  return o;
}

void BM_TreeFit(benchmark::State& state) {
  const auto& d = Data();
  for (auto _ : state) {
    auto m = ct::tree::FitDecisionTree(d, Options());
    benchmark::DoNotOptimize(m);
  }
  state.counters["rows"] = static_cast<double>(d.num_rows());
}
BENCHMARK(BM_TreeFit)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_TreePredictAll(benchmark::State& state) {
  const auto& d = Data();
  auto m = *ct::tree::FitDecisionTree(d, Options());
  const int nf = d.num_features();
  for (auto _ : state) {
    int64_t acc = 0;
    for (int64_t r = 0; r < d.num_rows(); ++r)
      acc += m.Predict(std::span<const double>(&d.values[r * nf], nf));
    benchmark::DoNotOptimize(acc);
  }
}
BENCHMARK(BM_TreePredictAll)->Unit(benchmark::kMillisecond);

// The floor under a batch predict on this input: one pass over the rows (100000 x 40 doubles,
// 32 MB, more than the caches hold), summing them and nothing else. Every row's seven looked-up
// values lie in its five cache lines, so a traversal reads about as much memory as this.
void BM_TreeReadRows(benchmark::State& state) {
  const auto& d = Data();
  for (auto _ : state) {
    uint64_t acc = 0;  // integer adds of the bits: no floating-point dependency chain, vectorised
    for (double v : d.values) acc += std::bit_cast<uint64_t>(v);
    benchmark::DoNotOptimize(acc);
  }
}
BENCHMARK(BM_TreeReadRows)->Unit(benchmark::kMillisecond);

void BM_TreePredictOne(benchmark::State& state) {
  const auto& d = Data();
  auto m = *ct::tree::FitDecisionTree(d, Options());
  const int nf = d.num_features();
  int64_t r = 0;
  for (auto _ : state) {
    auto p = m.Predict(std::span<const double>(&d.values[(r++ % d.num_rows()) * nf], nf));
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK(BM_TreePredictOne);

void BM_TreeDecisionPathOne(benchmark::State& state) {
  const auto& d = Data();
  auto m = *ct::tree::FitDecisionTree(d, Options());
  const int nf = d.num_features();
  for (auto _ : state) {
    auto p = m.Path(std::span<const double>(&d.values[0], nf));
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK(BM_TreeDecisionPathOne);

}  // namespace

int main(int argc, char** argv) {
  const auto& d = Data();
  auto m = ct::tree::FitDecisionTree(d, Options());
  if (!m.ok()) {
    std::cerr << m.status() << "\n";
    return 1;
  }
  auto ref = ct::util::ReadFile(DataDir() + "/sklearn_tree.txt");
  ct::tree::TextExportOptions all;
  all.max_depth = 100;
  const bool identical = ref.ok() && *ref == ct::tree::ExportText(*m, all);
  std::printf("data: %lld rows x %d features, %d classes; tree: %d nodes; identical to sklearn: %s\n",
              static_cast<long long>(d.num_rows()), d.num_features(), m->num_classes(), m->num_nodes(),
              ref.ok() ? (identical ? "yes" : "NO") : "no reference file");
  if (auto t = ct::util::ReadFile(DataDir() + "/sklearn_timing.json"); t.ok()) {
    auto j = nlohmann::json::parse(*t);
    std::printf("sklearn (same data, min of repeats): fit %.1f ms, predict all %.2f ms, predict one %.1f us\n",
                j["sklearn_fit_s_min"].get<double>() * 1e3, j["sklearn_predict_all_s_min"].get<double>() * 1e3,
                j["sklearn_predict_one_s"].get<double>() * 1e6);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return identical || !ref.ok() ? 0 : 1;
}
