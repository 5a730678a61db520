// Forward latency of the paper and lite presets (batch 1 and 16, 1 and 2 threads) and one lite
// training step (stage-1 + stage-2 losses at once, Adam). The counter "ms_per_pair" is
// milliseconds of wall time per stereo pair (Google Benchmark prints it with an "s" suffix).
//   build/bench/bench_model --benchmark_filter=Lite
#include <chrono>

#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <ego3dpose/core/heap.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/nn/losses.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace {

// As our executables do (core/heap.hpp), before the first tensor.
const ego3dpose::HeapPolicy kHeap = ego3dpose::keep_large_blocks();

using ego3dpose::model::Ego3DPoseNet;
using ego3dpose::model::Ego3DPoseOutput;
using ego3dpose::model::ModelConfig;

void forward(benchmark::State& state, const char* preset) {
  const auto batch = static_cast<int64_t>(state.range(0));
  const auto threads = static_cast<int>(state.range(1));
  torch::set_num_threads(threads);
  ego3dpose::model::set_inference_float_mode();
  ModelConfig config = ModelConfig::from_preset(preset);
  Ego3DPoseNet net(config);
  net->eval();
  ego3dpose::model::to_channels_last(*net);
  c10::InferenceMode inference;
  const int64_t s = config.image_size;
  torch::Tensor l = torch::randn({batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
  torch::Tensor r = torch::randn({batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
  (void)net->forward(l, r);  // warm-up
  for (auto _ : state) {
    Ego3DPoseOutput out = net->forward(l, r);
    benchmark::DoNotOptimize(out.stage2.pose.data_ptr<float>());
  }
  state.counters["ms_per_pair"] = benchmark::Counter(
      static_cast<double>(batch) * 1e-3,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_PaperForward(benchmark::State& state) {
  forward(state, "paper");
}
void BM_LiteForward(benchmark::State& state) {
  forward(state, "lite");
}

// One stage-1 step of the lite preset (its shared heatmap network, joint + PE losses, Adam) and
// one stage-2 step (autoencoder on the frozen heatmaps, all §6 terms).
void BM_LiteTrainStep(benchmark::State& state) {
  const auto batch = static_cast<int64_t>(state.range(0));
  torch::set_num_threads(static_cast<int>(state.range(1)));
  ModelConfig config = ModelConfig::from_preset("lite");
  Ego3DPoseNet net(config);
  net->train();
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(1e-3));
  const int64_t s = config.image_size;
  const int64_t h = config.heatmap_size();
  torch::Tensor l = torch::randn({batch, 3, s, s});
  torch::Tensor r = torch::randn({batch, 3, s, s});
  torch::Tensor gt_joint = torch::rand({batch, 30, h, h});
  torch::Tensor gt_pe = torch::rand({batch, 56, h, h});
  torch::Tensor lengths = torch::rand({batch, 2, 14}) * 10 + 1;
  torch::Tensor pose = torch::randn({batch, 16, 3}) * 30;
  torch::Tensor rot = torch::nn::functional::normalize(
      torch::randn({batch, 14, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const ego3dpose::model::LossWeights weights;
  const auto parents = config.skeleton().parents();
  for (auto _ : state) {
    adam.zero_grad();
    Ego3DPoseOutput out = net->forward(l, r, true);
    auto j = ego3dpose::model::joint_heatmap_loss(out.joint_heatmaps, gt_joint, weights);
    auto p = ego3dpose::model::pe_heatmap_loss(out.pe_heatmaps, gt_pe, lengths, weights);
    ego3dpose::model::Stage2LossInputs in;
    in.pose_pred = out.stage2.pose;
    in.pose_gt = pose;
    in.joint_heatmaps = out.joint_heatmaps;
    in.joint_reconstruction = out.stage2.reconstruction.slice(1, 0, 30);
    in.pe_heatmaps = out.pe_heatmaps;
    in.pe_reconstruction = out.stage2.reconstruction.slice(1, 30, 86);
    in.pixel_lengths = lengths;
    in.limb_rot_pred = out.stage2.limb_rot;
    in.limb_rot_gt = rot;
    auto s2 =
        ego3dpose::model::stage2_loss(in, parents, ego3dpose::model::Stage2Terms::full(), weights);
    (j.total + p.total + s2.total).backward();
    adam.step();
  }
  state.counters["ms_per_pair"] = benchmark::Counter(
      static_cast<double>(batch) * 1e-3,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

}  // namespace

// Wall-clock time: that is what a frame waits for.
BENCHMARK(BM_LiteForward)
    ->ArgsProduct({{1, 16}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// ~55 GMAC per pair: a few iterations (batch 16 is ~0.9 TMAC per iteration).
BENCHMARK(BM_PaperForward)
    ->ArgsProduct({{1}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(3);
BENCHMARK(BM_PaperForward)
    ->ArgsProduct({{16}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);
BENCHMARK(BM_LiteTrainStep)
    ->ArgsProduct({{16}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(5);
