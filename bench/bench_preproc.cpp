// Preprocessing one 1280×1024 stereo pair (EgoCap's sensor size) into 2×3×256×256 floats.
// Target: ≤ 2 ms per pair on one core. Run: build/bench/bench_preproc --benchmark_repetitions=5
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace {

using namespace ego3dpose;

StereoRig egocap_like_rig() {
  KannalaBrandtCamera::Params p;
  p.width = 1280;
  p.height = 1024;
  p.fx = p.fy = 310.0;
  p.cx = 641.3;  // off-centre so the crop is a real sub-rectangle
  p.cy = 511.5;
  StereoRig rig;
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  return rig;
}

void run_pair(benchmark::State& state, preproc::Interpolation interpolation) {
  cv::setNumThreads(1);  // one core, as the target says
  preproc::PreprocConfig config;
  config.interpolation = interpolation;
  const StereoRig rig = egocap_like_rig();
  preproc::StereoPreprocessor pre(rig, config);
  cv::Mat left(1024, 1280, CV_8UC3), right(1024, 1280, CV_8UC3);
  cv::randu(left, 0, 255);
  cv::randu(right, 0, 255);
  std::vector<float> out(pre.output_floats());
  for (auto _ : state) {
    const auto status = pre.run(left, right, preproc::ChannelOrder::kBgr, out.data());
    benchmark::DoNotOptimize(status);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("stereo pairs");
}

void BM_PreprocessStereo1280x1024Area(benchmark::State& state) {
  run_pair(state, preproc::Interpolation::kArea);
}
void BM_PreprocessStereo1280x1024Linear(benchmark::State& state) {
  run_pair(state, preproc::Interpolation::kLinear);
}

}  // namespace

BENCHMARK(BM_PreprocessStereo1280x1024Area)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_PreprocessStereo1280x1024Linear)->Unit(benchmark::kMillisecond)->MinTime(1.0);
