// `ego3dpose record --config FILE --out DIR [--frames N] [--seconds S]`: writes what a source
// delivers (cameras, a replay, the synthetic renderer) as a EuRoC/TUM-VI sequence that
// `capture.source: replay_euroc` replays. The recording is resumable (existing frames are kept)
// and its index files are written atomically at the end.
#include <csignal>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

#include "app_config.hpp"
#include "commands.hpp"
#include "sources.hpp"

namespace ego3dpose::app {
namespace {

struct RecordArgs {
  std::string config = "config/ego3dpose.yaml";
  std::string out;
  std::optional<std::string> source;
  int64_t frames = 300;
  double seconds = 0.0;
};

volatile std::sig_atomic_t g_interrupted = 0;

void run(const RecordArgs& args) {
  ConfigReader::Overrides overrides;
  if (args.source) overrides.emplace_back("capture.source", *args.source);
  const AppConfig config = load_app_config(args.config, overrides);
  SourceSetup setup = make_source(config, capture::real_syscalls());
  data::EurocWriter writer(args.out, setup.rig);
  const auto started = setup.source->start();
  if (!started.ok) throw std::runtime_error(setup.source->describe() + ": " + started.message);
  // Ctrl-C ends the recording cleanly (the index files are still written).
  g_interrupted = 0;
  std::signal(SIGINT, [](int) { g_interrupted = 1; });

  const int64_t start_ns = pipeline::monotonic_now_ns();
  const int64_t limit_ns = args.seconds > 0 ? static_cast<int64_t>(args.seconds * 1e9) : 0;
  int64_t written = 0;
  while (!g_interrupted && (args.frames == 0 || written < args.frames) &&
         (limit_ns == 0 || pipeline::monotonic_now_ns() - start_ns < limit_ns)) {
    capture::NextResult r = setup.source->next(std::chrono::milliseconds(200));
    if (r.status == capture::FrameStatus::kEndOfStream) break;
    if (r.status == capture::FrameStatus::kError) {
      throw std::runtime_error(setup.source->describe() + ": " + r.message);
    }
    if (r.status != capture::FrameStatus::kOk) continue;  // timeout, no signal: keep waiting
    if (!writer.has_frame(r.frame.timestamp_ns)) {
      writer.write_frame(r.frame.timestamp_ns, r.frame.left, r.frame.right);
    }
    ++written;
  }
  std::signal(SIGINT, SIG_DFL);
  setup.source->stop();
  writer.finish();
  const capture::DropCounters c = setup.source->counters();
  std::cout << fmt::format("recorded {} stereo frames from {} to {} ({} dropped by the source)\n",
                           written, setup.source->describe(), args.out, c.dropped());
}

}  // namespace

void add_record_command(CLI::App& app) {
  auto args = std::make_shared<RecordArgs>();
  auto* cmd = app.add_subcommand("record", "Record a source to a EuRoC/TUM-VI sequence for replay");
  cmd->add_option("--config", args->config, "Config file (its capture section picks the source)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output sequence folder")->required();
  cmd->add_option("--source", args->source, "Override capture.source");
  cmd->add_option("--frames", args->frames, "Stop after this many frames (0 = no limit)")
      ->capture_default_str();
  cmd->add_option("--seconds", args->seconds, "Stop after this long (0 = no limit)");
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
