#include <algorithm>
#include <chrono>
#include <ctime>
#include <stdexcept>

#include <torch/torch.h>

#include <ego3dpose/model/model_bench.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace ego3dpose::model {

namespace {

double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

ForwardTiming time_forward(const ModelConfig& config, const ForwardTimingOptions& options) {
  if (options.threads < 1 || options.batch < 1 || options.iterations < 1) {
    throw std::invalid_argument("time_forward: threads, batch and iterations must be ≥ 1");
  }
  torch::set_num_threads(options.threads);
  torch::manual_seed(0);
  set_inference_float_mode();
  Ego3DPoseNet net(config);
  net->eval();
  to_channels_last(*net);
  ForwardTiming timing;
  timing.parameters = count_parameters(*net);
  timing.macs_per_pair = forward_macs(config, options.reconstruct);
  if (options.stage1_only) {
    timing.parameters = 0;
    for (auto* m : net->heatmap_modules())
      timing.parameters += count_parameters(*m);
    timing.macs_per_pair = stage1_macs(config);
  }

  c10::InferenceMode inference;
  const int64_t s = config.image_size;
  torch::Tensor left =
      torch::randn({options.batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
  torch::Tensor right =
      torch::randn({options.batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
  auto run = [&] {
    if (options.stage1_only) {
      torch::Tensor joint, pe;
      net->heatmaps(left, right, joint, pe);
      return joint.defined() ? joint : pe;
    }
    return net->forward(left, right, options.reconstruct).stage2.pose;
  };
  for (int i = 0; i < options.warmup; ++i)
    (void)run();
  std::vector<double> cpu;
  for (int i = 0; i < options.iterations; ++i) {
    const double c0 = cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    torch::Tensor result = run();
    (void)result.data_ptr<float>();  // the result exists before the clock stops
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back(cpu_ms() - c0);
    timing.ms_per_batch.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  timing.median_ms_per_batch = median(timing.ms_per_batch);
  timing.median_ms_per_pair = timing.median_ms_per_batch / options.batch;
  timing.median_cpu_ms_per_pair = median(cpu) / options.batch;
  return timing;
}

double gemm_gflops(int n, int threads, int iterations) {
  torch::set_num_threads(threads);
  c10::InferenceMode inference;
  const torch::Tensor a = torch::randn({n, n});
  const torch::Tensor b = torch::randn({n, n});
  (void)torch::mm(a, b);  // warm-up
  std::vector<double> seconds;
  for (int i = 0; i < iterations; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    torch::Tensor c = torch::mm(a, b);
    (void)c.data_ptr<float>();
    seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  const double flops =
      2.0 * static_cast<double>(n) * static_cast<double>(n) * static_cast<double>(n);
  return flops / median(seconds) / 1e9;
}

}  // namespace ego3dpose::model
