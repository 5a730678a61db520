// The whole daemon in-process (run_daemon, the production path from config to sockets) on
// emulated V4L2 cameras running on the real clock: clients stay connected through a camera
// unplug, see "no_signal" meanwhile and get poses again soon after the replug; a client that
// never reads does not cost another client a single pose.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <torch/torch.h>
#include <unistd.h>

#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/wire.hpp>

#include "daemon.hpp"
#include "model/model_test_util.hpp"
#include "support/fake_systemd.hpp"
#include "support/ports.hpp"
#include "support/sequences.hpp"
#include "support/temp_dir.hpp"
#include "support/ws_client.hpp"

namespace ego3dpose {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr int kWidth = 160, kHeight = 120;

// Two 160×120 fisheye cameras (image circle of the frame height), 64×64 network input.
std::string write_rig(test::TempDir& dir) {
  std::string camera =
      "  camera: {model: kannala_brandt, width: 160, height: 120, fx: 38.2, fy: 38.2, cx: 79.5,"
      " cy: 59.5, skew: 0.0, k: [0, 0, 0, 0], image_circle_radius: 60,"
      " max_incidence_angle_deg: 95}\n";
  return dir.write("rig.yaml", "name: emulated-160\nleft:\n" + camera +
                                   "  T_device_from_cam: {translation: [-0.05, 0, 0]}\n"
                                   "right:\n" +
                                   camera + "  T_device_from_cam: {translation: [0.05, 0, 0]}\n");
}

struct DaemonUnderTest {
  test::TempDir dir;
  capture::V4l2Emulator kernel{capture::EmulatorClock::kReal};
  std::vector<uint16_t> ports = test::free_ports(3);
  uint16_t tcp_port = ports[0], json_port = ports[1], ws_port = ports[2];
  std::unique_ptr<test::FakeSystemd> systemd;
  std::thread thread;
  std::atomic<int> exit_code{-1};

  // `publish_extra`: more publish keys ("key: value, ...").
  explicit DaemonUnderTest(const std::string& publish_extra = "queue_depth: 64") {
    for (const char* node : {"/dev/video0", "/dev/video2"})
      kernel.add_camera(node, capture::EmulatedCameraSpec::uvc({{kWidth, kHeight}}));

    torch::manual_seed(5);
    const model::ModelConfig tiny = model::test_util::tiny_config();
    model::Ego3DPoseNet net(tiny);
    model::CheckpointInfo info;
    info.model = tiny;
    info.stage = "untrained";
    const std::string checkpoint = dir.file("tiny.ckpt");
    model::save_model(checkpoint, info, net);

    app::DaemonOptions options;
    options.config =
        dir.write("ego3dpose.yaml",
                  "rig: " + write_rig(dir) +
                      "\npreproc: {output_size: 64}\n"
                      "capture:\n  source: v4l2_pair\n  devices: [/dev/video0, /dev/video2]\n"
                      "  pixel_format: yuyv\n  width: 160\n  height: 120\n  fps: 30\n"
                      "  no_signal_after_ms: 300\n  retry_initial_ms: 50\n  retry_max_ms: 400\n"
                      "model: {checkpoint: " +
                      checkpoint +
                      ", threads: 1, warmup_runs: 1}\n"
                      "publish: {tcp_port: " +
                      std::to_string(tcp_port) + ", json_port: " + std::to_string(json_port) +
                      ", websocket_port: " + std::to_string(ws_port) + ", " + publish_extra +
                      "}\n"
                      "pipeline: {status_period_ms: 100}\n"
                      "vmc: {enabled: false}\n");
    options.system_calls = &kernel;
    options.exit_at_end = false;

    systemd = std::make_unique<test::FakeSystemd>(dir.file("notify.sock"));
    ::setenv("NOTIFY_SOCKET", systemd->path().c_str(), 1);
    thread = std::thread([this, options] { exit_code = app::run_daemon(options); });
  }

  // SIGTERM to the daemon's thread (it takes its signals with sigtimedwait); its exit code.
  int stop() {
    ::pthread_kill(thread.native_handle(), SIGTERM);
    thread.join();
    return exit_code.load();
  }

  ~DaemonUnderTest() {
    if (thread.joinable()) stop();
    ::unsetenv("NOTIFY_SOCKET");
  }
};

// Reads until a status in `state` arrives; false on timeout or a lost connection.
bool await_status(publish::PoseClient& client, const std::string& state,
                  std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    auto message = client.read(100ms);
    if (!message.ok()) {
      if (message.error() == "timeout") continue;
      ADD_FAILURE() << "connection lost: " << message.error();
      return false;
    }
    const auto* status = std::get_if<PipelineStatus>(&message.value());
    if (status && status->state == state) return true;
  }
  return false;
}

bool await_ws_status(test::WsClient& ws, const std::string& state,
                     std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  std::string text;
  while (Clock::now() < deadline) {
    if (ws.read(text)) {
      ADD_FAILURE() << "websocket connection lost";
      return false;
    }
    auto message = publish::decode_server_json(text);
    if (!message.ok()) continue;
    const auto* status = std::get_if<PipelineStatus>(&message.value());
    if (status && status->state == state) return true;
  }
  return false;
}

// The next pose marked valid (poses of a lost pair are sent invalid).
std::optional<PoseFrame> await_valid_pose(publish::PoseClient& client,
                                          std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    auto pose = client.read_pose(100ms);
    if (pose.ok() && pose.value().valid) return pose.value();
    if (!pose.ok() && pose.error() != "timeout") {
      ADD_FAILURE() << "connection lost: " << pose.error();
      return std::nullopt;
    }
  }
  return std::nullopt;
}

TEST(DaemonFaults, ClientsStayConnectedThroughAnUnplugAndPosesResumeSoonAfterTheReplug) {
  DaemonUnderTest daemon;
  ASSERT_TRUE(daemon.systemd->wait_for("READY=1", 60s)) << "the daemon never became ready";
  auto tcp = publish::PoseClient::connect("127.0.0.1", daemon.tcp_port, 5s);
  test::WsClient ws(daemon.ws_port);
  std::string hello;
  ASSERT_FALSE(ws.read(hello));
  ASSERT_TRUE(await_valid_pose(*tcp, 5s)) << "no pose from the emulated cameras";

  daemon.kernel.unplug("/dev/video2");
  EXPECT_TRUE(await_status(*tcp, "no_signal", 5s)) << "TCP client saw no no_signal status";
  EXPECT_TRUE(await_ws_status(ws, "no_signal", 5s)) << "WebSocket client saw no no_signal";
  // A longer outage: the daemon keeps answering (status messages keep coming).
  int outage_statuses = 0;
  for (const auto until = Clock::now() + 1500ms; Clock::now() < until;) {
    if (await_status(*tcp, "no_signal", 200ms)) ++outage_statuses;
  }
  EXPECT_GE(outage_statuses, 5);

  daemon.kernel.replug("/dev/video2");
  const auto replugged = Clock::now();
  ASSERT_TRUE(await_valid_pose(*tcp, 5s)) << "poses did not resume after the replug";
  const double resumed_s = std::chrono::duration<double>(Clock::now() - replugged).count();
  EXPECT_LT(resumed_s, 2.0) << "serving must resume within 2 s of the replug";
  RecordProperty("resumed_after_replug_ms", static_cast<int>(resumed_s * 1000));
  EXPECT_TRUE(await_ws_status(ws, "running", 5s)) << "WebSocket client missed the recovery";

  EXPECT_EQ(daemon.stop(), 0) << "SIGTERM must stop the daemon cleanly";
}

TEST(DaemonFaults, AClientThatNeverReadsCostsAnotherClientNoPose) {
  // Small socket buffers and queues, so the stalled client's queue overflows within a second.
  DaemonUnderTest daemon("queue_depth: 16, send_buffer_bytes: 4096");
  ASSERT_TRUE(daemon.systemd->wait_for("READY=1", 60s)) << "the daemon never became ready";

  // A JSON-lines client with a tiny receive buffer that never reads.
  const int stalled = ::socket(AF_INET, SOCK_STREAM, 0);
  const int small = 2048;
  ::setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof(small));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(daemon.json_port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::connect(stalled, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);

  // Two clients that read (binary and JSON lines) must see the same poses: whatever the
  // pipeline itself drops, the stalled client must not cost either of them one.
  auto binary = publish::PoseClient::connect("127.0.0.1", daemon.tcp_port, 5s);
  auto json = publish::PoseClient::connect("127.0.0.1", daemon.json_port, 5s);
  std::vector<uint64_t> seen[2];
  const auto deadline = Clock::now() + 20s;
  while ((seen[0].size() < 150 || seen[1].size() < 150) && Clock::now() < deadline) {
    publish::PoseClient* clients[2] = {binary.get(), json.get()};
    for (int c = 0; c < 2; ++c) {
      auto pose = clients[c]->read_pose(20ms);
      if (pose.ok())
        seen[c].push_back(pose.value().sequence);
      else
        ASSERT_EQ(pose.error(), "timeout");
    }
  }
  ASSERT_GE(seen[0].size(), 150u);
  ASSERT_GE(seen[1].size(), 150u);
  // Over the span both were reading: the same sequence numbers, in increasing order.
  for (const auto& list : seen)
    EXPECT_TRUE(std::is_sorted(list.begin(), list.end()));
  const test::SharedSpan shared = test::shared_span(seen[0], seen[1]);
  const std::vector<uint64_t> span[2] = {shared.a, shared.b};
  const uint64_t from = span[0].empty() ? 0 : span[0].front();
  const uint64_t to = span[0].empty() ? 0 : span[0].back();
  EXPECT_GE(span[0].size(), 120u);
  EXPECT_EQ(span[0], span[1]) << "a reading client lost poses next to the stalled one";

  // The stall was real: what the stalled client finally reads lacks poses of that span.
  std::string backlog;
  timeval wait{0, 300'000};
  ::setsockopt(stalled, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof(wait));
  char chunk[4096];
  // The daemon keeps publishing: read what had piled up, and a little more, then stop.
  const auto drain_until = Clock::now() + 2s;
  for (ssize_t n; Clock::now() < drain_until && (n = ::recv(stalled, chunk, sizeof(chunk), 0)) > 0;)
    backlog.append(chunk, static_cast<size_t>(n));
  ::close(stalled);
  size_t stalled_poses = 0;
  for (size_t start = 0, end; (end = backlog.find('\n', start)) != std::string::npos;
       start = end + 1) {
    auto message = publish::decode_server_json(backlog.substr(start, end - start));
    const auto* pose = message.ok() ? std::get_if<PoseFrame>(&message.value()) : nullptr;
    if (pose && pose->sequence >= from && pose->sequence <= to) ++stalled_poses;
  }
  EXPECT_LT(stalled_poses, span[0].size()) << "the stalled client lost nothing: no stall";
  RecordProperty("poses_to_readers", static_cast<int>(span[0].size()));
  RecordProperty("poses_to_stalled_client", static_cast<int>(stalled_poses));
  EXPECT_EQ(daemon.stop(), 0);
}

}  // namespace
}  // namespace ego3dpose
