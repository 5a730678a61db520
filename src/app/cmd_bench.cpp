// `ego3dpose bench model --preset NAME [--threads N] [--batch N]`: median forward latency of the
// whole network (stage 1 + stage 2, eval mode, random weights) per stereo pair. With
// `--profile FILE`, also the time per libtorch operator, as a Markdown table (docs/performance.md).
#include <algorithm>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/heap.hpp>
#include <ego3dpose/model/model_bench.hpp>
#include <ego3dpose/model/model_config.hpp>

#include "commands.hpp"

namespace ego3dpose::app {

namespace {

struct BenchModelArgs {
  std::string preset = "lite";
  std::string variant = "full";
  int threads = 2;
  int batch = 1;
  int iterations = 0;  // 0: chosen by preset
  int warmup = 2;
  bool stage1_only = false;
  bool lifter = false;
  bool mirror_average = false;
  std::string profile;  // Markdown file of the time per operator
};

// The profile as a person reads it: what was measured, the machine's yardstick, then operators.
std::string profile_table(const BenchModelArgs& args, const model::ForwardTimingOptions& options,
                          const model::ForwardTiming& timing, double gemm,
                          const model::ForwardProfile& profile) {
  const std::vector<model::OperatorTime>& rows = profile.operators;
  std::ostringstream out;
  out << fmt::format(
      "# Forward profile: preset {} variant {}{}{}{}\n\n"
      "threads {}, batch {}, {} profiled passes after {} warm-up; median {:.2f} ms per stereo "
      "pair unprofiled; this machine: 2048^2 fp32 GEMM {:.1f} GFLOP/s with {} threads; heap: "
      "{}.\n"
      "Self: the operator's own time, nested operators excluded (self times add up to the "
      "time the pass spends in operators); total: with them. Per stereo pair.\n\n"
      "| operator | calls | self ms | self % | total ms |\n|---|---:|---:|---:|---:|\n",
      args.preset, args.variant, args.lifter ? " + geometric lifter" : "",
      args.mirror_average ? ", mirror-averaged" : "", args.stage1_only ? " (stage 1 only)" : "",
      args.threads, args.batch, options.iterations, options.warmup, timing.median_ms_per_pair, gemm,
      args.threads, heap_policy().reason);
  double self_sum = 0.0;
  for (const auto& r : rows)
    self_sum += r.self_ms_per_pair;
  for (const auto& r : rows) {
    out << fmt::format("| {} | {:.1f} | {:.3f} | {:.1f} | {:.3f} |\n", r.name, r.calls_per_pair,
                       r.self_ms_per_pair, 100.0 * r.self_ms_per_pair / std::max(self_sum, 1e-12),
                       r.total_ms_per_pair);
  }
  out << fmt::format("| **all** | | {:.3f} | 100.0 | |\n", self_sum);
  out << "\n## Convolutions by shape\n\nEvery aten::conv2d call, by input and weight shape, "
         "with the kernel libtorch ran for it.\n\n"
         "| input | weight | kernel | calls | total ms |\n|---|---|---|---:|---:|\n";
  for (const auto& c : profile.convolutions) {
    out << fmt::format("| {} | {} | {} | {:.1f} | {:.3f} |\n", fmt::join(c.input_shape, "×"),
                       fmt::join(c.weight_shape, "×"), c.kernel.empty() ? "–" : c.kernel,
                       c.calls_per_pair, c.total_ms_per_pair);
  }
  return out.str();
}

void run_bench_model(const BenchModelArgs& args) {
  model::ModelConfig config = model::ModelConfig::from_preset(args.preset);
  config.variant = model::variant_from_string(args.variant);
  config.lifter.enabled = args.lifter;
  config.lifter.mirror_average = args.mirror_average;
  model::ForwardTimingOptions options;
  options.threads = args.threads;
  options.batch = args.batch;
  options.warmup = args.warmup;
  options.stage1_only = args.stage1_only;
  // The paper preset is ~55 GMAC per pair: a few iterations are enough for a stable median.
  options.iterations = args.iterations > 0 ? args.iterations : (args.preset == "paper" ? 5 : 50);
  const model::ForwardTiming t = model::time_forward(config, options);
  std::cout << fmt::format(
      "preset {} variant {}{}{}{}: {} parameters, {:.3f} GMAC per stereo pair\n", args.preset,
      args.variant, args.lifter ? " + geometric lifter" : "",
      args.mirror_average ? ", mirror-averaged" : "", args.stage1_only ? " (stage 1 only)" : "",
      t.parameters, t.macs_per_pair / 1e9);
  std::cout << fmt::format("threads {} batch {} iterations {}: median {:.2f} ms per batch\n",
                           args.threads, args.batch, options.iterations, t.median_ms_per_batch);
  std::cout << fmt::format("process CPU time {:.2f} ms per stereo pair (all threads)\n",
                           t.median_cpu_ms_per_pair);
  std::cout << fmt::format("median {:.2f} ms per stereo pair\n", t.median_ms_per_pair);
  const double gemm = model::gemm_gflops(2048, args.threads);
  std::cout << fmt::format("this machine: 2048^2 fp32 GEMM {:.1f} GFLOP/s with {} threads\n", gemm,
                           args.threads);
  std::cout << "heap: " << heap_policy().reason << "\n";
  if (!args.profile.empty()) {
    const model::ForwardProfile profile = model::profile_forward(config, options);
    write_file_atomically(args.profile, profile_table(args, options, t, gemm, profile));
    const std::vector<model::OperatorTime>& rows = profile.operators;
    std::cout << "operators by self time per stereo pair (all in " << args.profile << "):\n";
    for (size_t i = 0; i < rows.size() && i < 8; ++i) {
      std::cout << fmt::format("  {:<36} {:8.3f} ms  {:6.1f} calls\n", rows[i].name,
                               rows[i].self_ms_per_pair, rows[i].calls_per_pair);
    }
  }
}

}  // namespace

void add_bench_command(CLI::App& app) {
  auto* bench = app.add_subcommand("bench", "Measure the speed of components");
  bench->require_subcommand(1);
  auto* model_cmd =
      bench->add_subcommand("model", "Forward latency of the network per stereo pair");
  auto args = std::make_shared<BenchModelArgs>();
  model_cmd->add_option("--preset", args->preset, "Model preset (paper, lite)")
      ->check(CLI::IsMember(model::ModelConfig::preset_names()));
  model_cmd->add_option("--variant", args->variant,
                        "Variant (baseline, b+ph, b+sm, full, he+od, sm, egoglass)");
  model_cmd->add_option("--threads", args->threads, "Intra-op threads")->check(CLI::PositiveNumber);
  model_cmd->add_option("--batch", args->batch, "Stereo pairs per forward pass")
      ->check(CLI::PositiveNumber);
  model_cmd->add_option("--iterations", args->iterations, "Timed iterations (default by preset)")
      ->check(CLI::NonNegativeNumber);
  model_cmd->add_option("--warmup", args->warmup, "Untimed iterations first")
      ->check(CLI::NonNegativeNumber);
  model_cmd->add_flag("--stage1-only", args->stage1_only,
                      "Time only the heatmap networks (the released code's stage 1)");
  model_cmd->add_flag("--lifter", args->lifter,
                      "Stage 2 is the geometric lifter (model.lifter) instead of the autoencoder");
  model_cmd->add_flag(
      "--mirror-average", args->mirror_average,
      "Stage 1 also on the mirrored pair, maps averaged (model.lifter.mirror_average)");
  model_cmd->add_option("--profile", args->profile,
                        "Also write the time per libtorch operator to this Markdown file");
  model_cmd->callback([args] { run_bench_model(*args); });
}

}  // namespace ego3dpose::app
