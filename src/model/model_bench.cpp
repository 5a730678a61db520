#include <algorithm>
#include <chrono>
#include <ctime>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <tuple>

#include <torch/csrc/autograd/profiler_legacy.h>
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

// The model with random weights in inference form, and a pass over random stereo input.
struct ForwardBench {
  ForwardBench(const ModelConfig& config, const ForwardTimingOptions& timing_options)
      : net(config), options(timing_options) {
    if (options.threads < 1 || options.batch < 1 || options.iterations < 1) {
      throw std::invalid_argument("bench model: threads, batch and iterations must be ≥ 1");
    }
    torch::set_num_threads(options.threads);
    net->eval();
    to_channels_last(*net);
    fold_batchnorm(*net);  // the inference form PoseEstimator runs
    const int64_t s = config.image_size;
    c10::InferenceMode inference;
    left = torch::randn({options.batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
    right = torch::randn({options.batch, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
  }
  torch::Tensor run() {
    c10::InferenceMode inference;
    torch::Tensor result;
    if (options.stage1_only) {
      torch::Tensor joint, pe;
      net->stage1(left, right, joint, pe);
      result = joint.defined() ? joint : pe;
    } else {
      result = net->forward(left, right, options.reconstruct).stage2.pose;
    }
    (void)result.data_ptr<float>();  // the result exists before the clock stops
    return result;
  }
  void warm_up() {
    for (int i = 0; i < options.warmup; ++i)
      (void)run();
  }

  Ego3DPoseNet net;
  ForwardTimingOptions options;
  torch::Tensor left, right;
};

// Seeds and float mode first: the random weights are the same from run to run.
ForwardBench make_bench(const ModelConfig& config, const ForwardTimingOptions& options) {
  torch::manual_seed(0);
  set_inference_float_mode();
  return ForwardBench(config, options);
}

}  // namespace

ForwardTiming time_forward(const ModelConfig& config, const ForwardTimingOptions& options) {
  ForwardBench bench = make_bench(config, options);
  ForwardTiming timing;
  timing.parameters = count_parameters(*bench.net);
  timing.macs_per_pair = forward_macs(config, options.reconstruct);
  if (options.stage1_only) {
    timing.parameters = 0;
    for (auto* m : bench.net->heatmap_modules())
      timing.parameters += count_parameters(*m);
    timing.macs_per_pair = stage1_macs(config);
  }
  bench.warm_up();
  std::vector<double> cpu;
  for (int i = 0; i < options.iterations; ++i) {
    const double c0 = cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    (void)bench.run();
    const auto t1 = std::chrono::steady_clock::now();
    cpu.push_back(cpu_ms() - c0);
    timing.ms_per_batch.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  timing.median_ms_per_batch = median(timing.ms_per_batch);
  timing.median_ms_per_pair = timing.median_ms_per_batch / options.batch;
  timing.median_cpu_ms_per_pair = median(cpu) / options.batch;
  return timing;
}

namespace {

namespace profiler = torch::autograd::profiler;

// One closed operator range of a profile: its time, its own time (nested ranges excluded) and,
// for a convolution, the first convolution kernel that ran inside it.
struct RangeTime {
  const profiler::LegacyEvent* push = nullptr;
  std::string name;
  double total_us = 0.0, self_us = 0.0;
  std::string kernel;
};

bool is_convolution_kernel(const std::string& name) {
  return name == "aten::mkldnn_convolution" || name == "aten::thnn_conv2d" ||
         name == "aten::_slow_conv2d_forward" || name == "aten::slow_conv_dilated2d" ||
         name == "aten::_nnpack_spatial_convolution";
}

// Ranges nest per thread: a pop closes the latest open push.
void for_each_range(const profiler::thread_event_lists& lists,
                    const std::function<void(const RangeTime&)>& on_range) {
  struct Open {
    RangeTime range;
    double children_us = 0.0;
  };
  for (const auto& events : lists) {
    std::vector<Open> stack;
    for (const profiler::LegacyEvent& e : events) {
      if (e.kind() == profiler::EventKind::PushRange) {
        Open open;
        open.range.push = &e;
        open.range.name = e.name();
        if (is_convolution_kernel(open.range.name)) {
          for (auto it = stack.rbegin(); it != stack.rend(); ++it) {
            if (it->range.name != "aten::conv2d") continue;
            if (it->range.kernel.empty()) it->range.kernel = open.range.name;
            break;
          }
        }
        stack.push_back(std::move(open));
      } else if (e.kind() == profiler::EventKind::PopRange && !stack.empty()) {
        Open open = std::move(stack.back());
        stack.pop_back();
        open.range.total_us = open.range.push->cpuElapsedUs(e);
        open.range.self_us = open.range.total_us - open.children_us;
        if (!stack.empty()) stack.back().children_us += open.range.total_us;
        on_range(open.range);
      }
    }
  }
}

}  // namespace

ForwardProfile profile_forward(const ModelConfig& config, const ForwardTimingOptions& options) {
  ForwardBench bench = make_bench(config, options);
  bench.warm_up();
  // Recording shapes slows every operator, the cheap ones most: the operator table comes from
  // passes without it, the per-shape convolution table from passes with it.
  const auto record = [&](bool shapes) {
    profiler::enableProfilerLegacy(torch::profiler::impl::ProfilerConfig(
        torch::profiler::impl::ProfilerState::CPU, /*report_input_shapes=*/shapes));
    for (int i = 0; i < options.iterations; ++i)
      (void)bench.run();
    return profiler::disableProfilerLegacy();
  };
  const profiler::thread_event_lists lists = record(false);
  const profiler::thread_event_lists shaped_lists = record(true);

  std::map<std::string, OperatorTime> by_name;
  for_each_range(lists, [&](const RangeTime& r) {
    OperatorTime& row = by_name[r.name];
    row.name = r.name;
    row.calls_per_pair += 1.0;
    row.total_ms_per_pair += r.total_us * 1e-3;
    row.self_ms_per_pair += r.self_us * 1e-3;
  });
  std::map<std::tuple<std::vector<int64_t>, std::vector<int64_t>, std::string>, ConvolutionTime>
      by_shape;
  for_each_range(shaped_lists, [&](const RangeTime& r) {
    if (r.name != "aten::conv2d") return;
    const std::vector<std::vector<int64_t>> shapes = r.push->shapes();
    const std::vector<int64_t> input = shapes.size() > 0 ? shapes[0] : std::vector<int64_t>{};
    const std::vector<int64_t> weight = shapes.size() > 1 ? shapes[1] : std::vector<int64_t>{};
    ConvolutionTime& conv = by_shape[{input, weight, r.kernel}];
    conv.input_shape = input;
    conv.weight_shape = weight;
    conv.kernel = r.kernel;
    conv.calls_per_pair += 1.0;
    conv.total_ms_per_pair += r.total_us * 1e-3;
  });
  const double pairs = static_cast<double>(options.iterations) * options.batch;
  ForwardProfile profile;
  for (auto& [name, row] : by_name) {
    row.calls_per_pair /= pairs;
    row.self_ms_per_pair /= pairs;
    row.total_ms_per_pair /= pairs;
    profile.operators.push_back(row);
  }
  std::sort(profile.operators.begin(), profile.operators.end(),
            [](const OperatorTime& a, const OperatorTime& b) {
              return a.self_ms_per_pair > b.self_ms_per_pair;
            });
  for (auto& [key, conv] : by_shape) {
    conv.calls_per_pair /= pairs;
    conv.total_ms_per_pair /= pairs;
    profile.convolutions.push_back(conv);
  }
  std::sort(profile.convolutions.begin(), profile.convolutions.end(),
            [](const ConvolutionTime& a, const ConvolutionTime& b) {
              return a.total_ms_per_pair > b.total_ms_per_pair;
            });
  return profile;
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
