#pragma once
// `ego3dposed`: the service. Loads the config, the model and the source, serves poses until
// SIGTERM/SIGINT (graceful: stop capture, drain, close clients), reloads on SIGHUP what can be
// reloaded, and talks to systemd (READY=1 after the model is warm and the sockets are bound,
// WATCHDOG=1 from the processing loop, STATUS= with rate and latency).

#include <optional>
#include <string>

namespace ego3dpose::capture {
class Syscalls;
class IioSyscalls;
}  // namespace ego3dpose::capture

namespace ego3dpose::app {

struct DaemonOptions {
  std::string config = "config/ego3dpose.yaml";
  // Command-line overrides of config keys.
  std::optional<std::string> source;     // capture.source
  std::optional<std::string> replay;     // capture.replay.path
  std::optional<double> rate;            // capture.replay.rate / synthetic.rate_hz
  std::optional<bool> loop;              // capture.replay.loop
  std::optional<std::string> model;      // model.checkpoint
  std::optional<std::string> bind;       // publish.bind_address
  std::optional<int> tcp_port;           // publish.tcp_port
  std::optional<int> json_port;          // publish.json_port
  std::optional<int> websocket_port;     // publish.websocket_port
  std::optional<std::string> log_level;  // logging.level
  std::optional<std::string> vmc;        // "HOST:PORT": vmc.enabled, vmc.host, vmc.port
  bool no_vmc = false;                   // vmc.enabled false (tests: never the default port)
  // Exit after this many poses (tests, benchmarks); 0 = run until a signal or end of stream.
  uint64_t max_poses = 0;
  // Exit when a replay ends (default) or keep serving status until a signal.
  bool exit_at_end = true;
  // The system calls V4L2 capture goes through; null: the kernel's. In-process tests pass the
  // emulated kernel (capture::V4l2Emulator) and stop the daemon with pthread_kill(SIGTERM).
  capture::Syscalls* system_calls = nullptr;
  // The system calls an IIO IMU is read through (capture::IioEmulator in tests); null: the
  // kernel's.
  capture::IioSyscalls* iio_system_calls = nullptr;
};

// Returns the process exit code: 0 after a clean stop, 2 for a bad config, 1 for other start-up
// failures. Never throws.
int run_daemon(const DaemonOptions& options);

// publish.viewer_root left empty: the bundle beside the executable, where both the build tree
// (build/bin → build/share) and `cmake --install` (PREFIX/bin → PREFIX/share) put it.
std::string default_viewer_root();

}  // namespace ego3dpose::app
