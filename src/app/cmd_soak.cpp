// `ego3dpose soak --duration S [--fault-every S] [--model CKPT] [--report FILE]`: the daemon
// (run_daemon, the production path) on an emulated V4L2 camera pair in real time, with a client
// connected, and a fault injected every few seconds: a camera unplugged and replugged, corrupt
// MJPEG frames, an EAGAIN storm, timestamps jumping back, one eye going silent. Reports frames
// processed, drops by reason, client reconnects and the resident memory (after warm-up, peak,
// final): the figures of docs/reliability.md "Soak".
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/ports.hpp>

#include "commands.hpp"
#include "daemon.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct SoakArgs {
  double duration_s = 60;
  double fault_every_s = 10;
  std::string model = "models/ego3dpose-lite.ckpt";
  std::string report;
};

size_t rss_kib() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

// What the connected client saw.
struct ClientTally {
  std::mutex mutex;
  uint64_t poses = 0, no_signal_statuses = 0, reconnects = 0;
  PipelineStatus last_status;
};

void run(const SoakArgs& args) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("ego3dpose-soak-{}", ::getpid());
  fs::create_directories(dir);
  const std::string camera =
      "  camera: {model: kannala_brandt, width: 320, height: 240, fx: 76.4, fy: 76.4, cx: 159.5,"
      " cy: 119.5, skew: 0.0, k: [0, 0, 0, 0], image_circle_radius: 120,"
      " max_incidence_angle_deg: 95}\n";
  write_file_atomically((dir / "rig.yaml").string(),
                        "name: emulated-320\nleft:\n" + camera +
                            "  T_device_from_cam: {translation: [-0.05, 0, 0]}\nright:\n" + camera +
                            "  T_device_from_cam: {translation: [0.05, 0, 0]}\n");
  const uint16_t port = publish::free_loopback_port();
  DaemonOptions options;
  options.config = (dir / "soak.yaml").string();
  write_file_atomically(
      options.config, "rig: " + (dir / "rig.yaml").string() +
                          "\ncapture:\n  source: v4l2_pair\n  devices: [/dev/video0, /dev/video2]\n"
                          "  pixel_format: mjpeg\n  width: 320\n  height: 240\n  fps: 30\n"
                          "  no_signal_after_ms: 500\n"
                          "model: {checkpoint: " +
                          fs::absolute(args.model).string() +
                          ", threads: 2}\n"
                          "publish: {tcp_port: " +
                          std::to_string(port) +
                          ", json_enabled: false, websocket_enabled: false}\n"
                          "vmc: {enabled: false}\nlogging: {level: warn}\n");

  capture::V4l2Emulator kernel(capture::EmulatorClock::kReal);
  for (const char* node : {"/dev/video0", "/dev/video2"})
    kernel.add_camera(node, capture::EmulatedCameraSpec::uvc({{320, 240}}));
  options.system_calls = &kernel;
  options.exit_at_end = false;
  std::atomic<int> exit_code{-1};
  std::thread daemon([&] { exit_code = run_daemon(options); });

  ClientTally tally;
  std::atomic<bool> stop{false};
  std::thread client([&] {
    std::unique_ptr<publish::PoseClient> c;
    bool first = true;
    while (!stop) {
      if (!c) {
        try {
          c = publish::PoseClient::connect("127.0.0.1", port, std::chrono::seconds(2));
          if (!first) ++tally.reconnects;
          first = false;
        } catch (const std::exception&) {
          std::this_thread::sleep_for(std::chrono::milliseconds(200));  // still starting
          continue;
        }
      }
      auto m = c->read(std::chrono::milliseconds(500));
      if (!m.ok()) {
        if (m.error() != "timeout") c.reset();
        continue;
      }
      std::lock_guard<std::mutex> lock(tally.mutex);
      if (std::holds_alternative<PoseFrame>(m.value())) ++tally.poses;
      if (const auto* s = std::get_if<PipelineStatus>(&m.value())) {
        tally.last_status = *s;
        if (s->state == "no_signal") ++tally.no_signal_statuses;
      }
    }
  });

  const auto start = Clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const double warmup_s = std::min(30.0, 0.1 * args.duration_s);
  size_t rss_warm = 0, rss_peak = 0;
  int faults = 0;
  uint64_t poses_at_last_fault = 0;  // what came after it shows the daemon recovered from all
  double next_fault = args.fault_every_s;
  while (elapsed() < args.duration_s) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    const size_t rss = rss_kib();
    if (elapsed() >= warmup_s) {
      if (rss_warm == 0) rss_warm = rss;
      rss_peak = std::max(rss_peak, rss);
    }
    // No fault in the last interval: the report's rates are those of a recovered daemon.
    if (elapsed() < next_fault || next_fault > args.duration_s - args.fault_every_s) continue;
    next_fault += args.fault_every_s;
    {
      std::lock_guard<std::mutex> lock(tally.mutex);
      poses_at_last_fault = tally.poses;
    }
    switch (faults++ % 5) {
      case 0:
        kernel.unplug("/dev/video2");
        std::this_thread::sleep_for(std::chrono::seconds(1));
        kernel.replug("/dev/video2");
        break;
      case 1:
        kernel.corrupt_frames("/dev/video0", capture::Corruption::kGarbage, 5);
        break;
      case 2:
        kernel.eagain_storm("/dev/video2", 50);
        break;
      case 3:
        kernel.jump_timestamps("/dev/video0", -1'000'000'000);
        break;
      case 4:
        kernel.stop_frames("/dev/video0", true);
        std::this_thread::sleep_for(std::chrono::seconds(1));
        kernel.stop_frames("/dev/video0", false);
        break;
    }
  }
  const size_t rss_final = rss_kib();
  ::pthread_kill(daemon.native_handle(), SIGTERM);
  daemon.join();
  stop = true;
  client.join();
  fs::remove_all(dir);

  nlohmann::json report;
  {
    std::lock_guard<std::mutex> lock(tally.mutex);
    report["duration_s"] = args.duration_s;
    report["faults_injected"] = faults;
    report["poses_received"] = tally.poses;
    report["poses_after_last_fault"] = tally.poses - poses_at_last_fault;
    report["no_signal_statuses"] = tally.no_signal_statuses;
    report["client_reconnects"] = tally.reconnects;
    report["frames_in_per_s"] = tally.last_status.frames_in_per_s;
    report["frames_out_per_s"] = tally.last_status.frames_out_per_s;
    report["latency_p99_ms"] = tally.last_status.latency_p99_ms;
    report["drops"] = tally.last_status.drops;
  }
  report["rss_kib"] = {{"after_warmup", rss_warm}, {"peak", rss_peak}, {"final", rss_final}};
  report["rss_growth_after_warmup_kib"] =
      static_cast<int64_t>(rss_final) - static_cast<int64_t>(rss_warm);
  report["daemon_exit_code"] = exit_code.load();
  std::cout << report.dump(2) << "\n";
  if (!args.report.empty()) write_file_atomically(args.report, report.dump(2) + "\n");
  if (exit_code.load() != 0)
    throw std::runtime_error("the daemon exited with " + std::to_string(exit_code.load()));
}

}  // namespace

void add_soak_command(CLI::App& app) {
  auto args = std::make_shared<SoakArgs>();
  auto* cmd = app.add_subcommand(
      "soak", "Run the daemon on emulated cameras with periodic faults and report what it did");
  cmd->add_option("--duration", args->duration_s, "Seconds to run")->capture_default_str();
  cmd->add_option("--fault-every", args->fault_every_s, "Seconds between injected faults")
      ->capture_default_str();
  cmd->add_option("--model", args->model, "Checkpoint")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  cmd->add_option("--report", args->report, "Also write the report as JSON");
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
