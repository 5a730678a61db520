// The pipeline's own cost per frame, without the network: pooled 1024×1024 stereo frames through
// capture → preprocessing → (no-op model) → a sink, stepped in one thread. The threaded
// hand-off adds one lock-free exchange and, when the consumer sleeps, one semaphore post.
// Target < 1 ms per frame. Run: build/bench/bench_pipeline --benchmark_repetitions=5
#include <algorithm>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

namespace {

using namespace ego3dpose;

class PooledSource final : public capture::FrameSource {
 public:
  PooledSource(int size, uint64_t frames) : pool_(8, size, size, CV_8UC3), frames_(frames) {}
  capture::StartResult start() override { return {}; }
  capture::NextResult next(std::chrono::nanoseconds) override {
    capture::NextResult r;
    if (sequence_ >= frames_) {
      r.status = capture::FrameStatus::kEndOfStream;
      return r;
    }
    capture::PoolLease left = pool_.acquire(), right = pool_.acquire();
    if (!left || !right) {
      r.status = capture::FrameStatus::kTimeout;  // consumer holds them; try again
      return r;
    }
    r.status = capture::FrameStatus::kOk;
    r.frame.left = left.image();
    r.frame.right = right.image();
    r.frame.timestamp_ns = pipeline::monotonic_now_ns();
    r.frame.sequence = sequence_++;
    r.frame.leases[0] = std::move(left);
    r.frame.leases[1] = std::move(right);
    return r;
  }
  void stop() override {}
  capture::DropCounters counters() const override { return {}; }
  std::string describe() const override { return "pooled"; }

 private:
  capture::FramePool pool_;
  uint64_t frames_;
  uint64_t sequence_ = 0;
};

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

StereoRig rig_of(int size) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = size;
  p.fx = p.fy = size * 0.3;
  p.cx = p.cy = size / 2.0 - 0.5;
  StereoRig rig;
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  return rig;
}

// Stepped: every stage in one thread, per frame.
void BM_PipelineSteppedPerFrame1024(benchmark::State& state) {
  cv::setNumThreads(1);
  const StereoRig rig = rig_of(1024);
  preproc::StereoPreprocessor pre(rig, preproc::PreprocConfig{});
  PooledSource source(1024, UINT64_MAX);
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
