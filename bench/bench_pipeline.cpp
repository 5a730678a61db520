// The pipeline's own cost per frame, without the network: pooled 1024×1024 stereo frames through
// capture → preprocessing → (no-op model) → a sink, stepped in one thread. The threaded
// hand-off adds one lock-free exchange and, when the consumer sleeps, one semaphore post.
// Target < 1 ms per frame. Run: build/bench/bench_pipeline --benchmark_repetitions=5
#include <algorithm>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

#include "support/frame_sources.hpp"

namespace {

using namespace ego3dpose;

class NoModel final : public pipeline::PoseModel {
 public:
  void estimate(const float* input, PoseFrame& out) override {
    out.joints_m[0] = input[0];
    out.valid = true;
  }
};

class CountingSink final : public pipeline::PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>& pose) override {
    benchmark::DoNotOptimize(pose->joints_m[0]);
  }
  void publish_status(const PipelineStatus&) override {}
};

// Stepped: every stage in one thread, per frame.
void BM_PipelineSteppedPerFrame1024(benchmark::State& state) {
  cv::setNumThreads(1);
  const StereoRig rig = test::square_rig(1024);
  preproc::StereoPreprocessor pre(rig, preproc::PreprocConfig{});
  test::PooledSource source(1024);
  NoModel model;
  CountingSink sink;
  pipeline::PipelineConfig config;
  config.status_period_ms = 60000;
  pipeline::Pipeline p(source, pre, model, {&sink}, config);
  for (auto _ : state) {
    benchmark::DoNotOptimize(p.step(std::chrono::milliseconds(10)));
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_PipelineSteppedPerFrame1024)->Unit(benchmark::kMillisecond)->MinTime(1.0);
