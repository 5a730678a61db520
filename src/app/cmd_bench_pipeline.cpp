// `ego3dpose bench pipeline --model CKPT --sequence DIR [--rate HZ] [--poses N]`: the serving
// path end to end — EuRoC replay → newest-wins hand-off → preprocessing → network → TCP server →
// a client on loopback — and its capture-timestamp-to-socket latency and rates.
#include <algorithm>
#include <atomic>
#include <iostream>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/threads.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/pipeline/euroc_replay.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/pose_server.hpp>

#include "commands.hpp"
#include "serving.hpp"

namespace ego3dpose::app {
namespace {

struct BenchPipelineArgs {
  std::string model;
  std::string sequence;
  double rate = 30.0;
  int poses = 300;
  int threads = 2;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  const size_t k =
      std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

void run(const BenchPipelineArgs& args) {
  capture::CaptureConfig capture;
  capture.source = capture::SourceKind::kReplayEuroc;
  capture.replay_path = args.sequence;
  capture.replay_rate = args.rate;
  capture.replay_loop = true;
  auto replay = pipeline::make_euroc_replay(capture, capture::monotonic_clock());

  model::PoseEstimatorConfig ec;
  ec.checkpoint = args.model;
  ec.threads = args.threads;
  model::PoseEstimator estimator(ec);
  preproc::PreprocConfig pc;
  pc.output_size = estimator.image_size();
  preproc::StereoPreprocessor preprocessor(replay.rig, pc);

  publish::PublishConfig publish;
  publish.tcp_port = 0;
  publish.json_enabled = false;
  publish.websocket_enabled = false;
  publish::PoseServer server(publish, publish::make_hello(unrealego_skeleton(), "ego3dpose bench"));
  server.start();

  EstimatorModel model(estimator);
  ServerSink sink(server);
  pipeline::PipelineConfig config;
  pipeline::Pipeline pipeline(*replay.source, preprocessor, model, {&sink}, config);

  auto client =
      publish::PoseClient::connect("127.0.0.1", server.tcp_port(), std::chrono::seconds(5));
  const auto started = pipeline.start();
  if (!started.ok) throw std::runtime_error(started.message);

  // The first poses include the network's last warm-up effects and the pacer's start.
  constexpr int kWarmup = 20;
  std::vector<double> latency_ms;
  latency_ms.reserve(static_cast<size_t>(args.poses));
  uint64_t first_sequence = 0, last_sequence = 0;
  int64_t first_ns = 0, last_ns = 0;
  std::vector<ThreadCpu> threads_at_start;
  for (int received = 0; received < kWarmup + args.poses;) {
    auto pose = client->read_pose(std::chrono::seconds(10));
    if (!pose.ok()) throw std::runtime_error("client: " + pose.error());
    const int64_t now = pipeline::monotonic_now_ns();
    ++received;
    if (received <= kWarmup) continue;
    if (latency_ms.empty()) {
      first_sequence = pose.value().sequence;
      first_ns = now;
      threads_at_start = thread_cpu_times();
    }
    last_sequence = pose.value().sequence;
    last_ns = now;
    latency_ms.push_back(static_cast<double>(now - pose.value().times.capture_ns) / 1e6);
  }
  const std::vector<NamedCpu> thread_cpu = cpu_by_name(threads_at_start, thread_cpu_times());
  const auto status = pipeline.status();
  pipeline.stop();
  server.stop();

  const double seconds = static_cast<double>(last_ns - first_ns) / 1e9;
  const double frames_in = static_cast<double>(last_sequence - first_sequence + 1);
  std::cout << fmt::format(
      "pipeline, {} at {} ({} threads): {} poses received in {:.2f} s\n"
      "  poses out {:.1f}/s, frames in {:.1f}/s, delivered {:.1f}% of frames\n"
      "  capture -> client socket latency: p50 {:.1f} ms, p90 {:.1f} ms, p99 {:.1f} ms, max {:.1f} "
      "ms\n"
      "  pipeline's own report: p50 {:.1f} ms p99 {:.1f} ms (capture -> handed to publishers), "
      "stale drops {}\n",
      args.model, args.rate > 0 ? fmt::format("{} Hz", args.rate) : std::string("full speed"),
      args.threads, latency_ms.size(), seconds, static_cast<double>(latency_ms.size()) / seconds,
      frames_in / seconds, 100.0 * static_cast<double>(latency_ms.size()) / frames_in,
      percentile(latency_ms, 50), percentile(latency_ms, 90), percentile(latency_ms, 99),
      *std::max_element(latency_ms.begin(), latency_ms.end()), status.latency_p50_ms,
      status.latency_p99_ms, status.drops.count("stale") ? status.drops.at("stale") : 0);
  // Which threads the cores went to (e3p-inference includes libtorch's OpenMP workers it
  // started; this process's main thread is the benchmark's client).
  const double poses = static_cast<double>(latency_ms.size());
  std::cout
      << "  CPU by thread (from /proc, in clock ticks): name, threads, ms per pose, share of one "
         "core\n";
  for (const NamedCpu& t : thread_cpu) {
    if (t.cpu_ns == 0) continue;
    const double ms = static_cast<double>(t.cpu_ns) / 1e6;
    std::cout << fmt::format("    {:<16} {:>2} {:>7.2f} ms {:>5.1f} %\n", t.name, t.threads,
                             ms / poses, 100.0 * ms / 1e3 / seconds);
  }
}

}  // namespace

void add_bench_pipeline_command(CLI::App& app) {
  CLI::App* bench = app.get_subcommand("bench");
  auto args = std::make_shared<BenchPipelineArgs>();
  auto* cmd = bench->add_subcommand(
      "pipeline", "Replay a EuRoC sequence through the whole serving path to a TCP client");
  cmd->add_option("--model", args->model, "Checkpoint")->required()->check(CLI::ExistingFile);
  cmd->add_option("--sequence", args->sequence, "EuRoC/TUM-VI sequence folder")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--rate", args->rate, "Replay rate in Hz (0 = as fast as possible)")
      ->capture_default_str();
  cmd->add_option("--poses", args->poses, "Poses to measure (after 20 warm-up poses)")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Network threads")->capture_default_str();
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
