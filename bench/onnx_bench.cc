// OpenCV dnn's forward pass of an ONNX model (the pretrained encoder's backbone), one
// 1x3x224x224 input, on the threads CT_BENCH_THREADS says (default 1), against PyTorch eager on
// the same file's weights in bench/torch_forward_timing.py (scripts/bench.sh runs both).
//
//   CT_BENCH_ONNX=/tmp/resnet18.onnx CT_BENCH_THREADS=1 build/bin/onnx_bench
#include <cstdlib>
#include <string>

#include "benchmark/benchmark.h"
#include "opencv2/core.hpp"
#include "opencv2/dnn.hpp"

namespace {

void BM_OnnxForward(benchmark::State& state) {
  const char* path = std::getenv("CT_BENCH_ONNX");
  if (!path) {
    state.SkipWithError("set CT_BENCH_ONNX to an .onnx file (scripts/export_resnet18.py --random-init 0)");
    return;
  }
  const char* threads = std::getenv("CT_BENCH_THREADS");
  cv::setNumThreads(threads ? std::atoi(threads) : 1);
  cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
  cv::Mat input(std::vector<int>{1, 3, 224, 224}, CV_32F);
  cv::randu(input, -2.0f, 2.0f);
  net.setInput(input);
  net.forward();  // first run: allocation and layer set-up, not timed
  for (auto _ : state) {
    net.setInput(input);
    cv::Mat out = net.forward();
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["threads"] = cv::getNumThreads();
}
BENCHMARK(BM_OnnxForward)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
