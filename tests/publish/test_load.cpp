// Load: 100 concurrent clients (binary TCP, JSON lines, WebSocket) at a steady pose rate next to
// one client that never reads; a flood of connections beyond the client limit. Every reading
// client gets every pose in order; the flood is refused with a message; memory stays flat.
// The publisher's cost per pose with 1 and with 100 clients is recorded (RecordProperty), not
// asserted: timing belongs to benchmarks on this shared machine.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include <unistd.h>

#include <ego3dpose/publish/pose_server.hpp>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>

#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/wire.hpp>

#include "support/ws_client.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr int kBinary = 40, kJson = 30, kWebSocket = 30;
constexpr int kReaders = kBinary + kJson + kWebSocket;
constexpr uint64_t kPoses = 180;  // 3 s at 60 Hz
// ThreadSanitizer slows every reader thread 5-15x; on 2 cores 100 of them then fall more than
// the queue's second behind at 60 Hz and the test would measure the sanitizer, not the server.
// Under TSan the poses come at 15 Hz: the same 180 poses, the same queue depth in poses.
#if defined(__SANITIZE_THREAD__)
constexpr auto kPosePeriod = std::chrono::nanoseconds(66'666'667);
#else
constexpr auto kPosePeriod = std::chrono::nanoseconds(16'666'667);
#endif

std::shared_ptr<const PoseFrame> pose(uint64_t seq) {
  auto p = std::make_shared<PoseFrame>();
  p->sequence = seq;
  p->times.capture_ns = 1'000'000'000 + static_cast<int64_t>(seq) * 16'666'667;
  p->valid = true;
  return p;
}

size_t resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  size_t pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * static_cast<size_t>(::sysconf(_SC_PAGESIZE));
}

// Publishes kPoses every kPosePeriod from `first`; returns each publish() call's duration.
std::vector<double> publish_steadily(PoseServer& server, uint64_t first) {
  std::vector<double> cost_us;
  auto next = Clock::now();
  for (uint64_t i = 0; i < kPoses; ++i) {
    next += kPosePeriod;
    std::this_thread::sleep_until(next);
    const auto p = pose(first + i);
    const auto t0 = Clock::now();
    server.publish(p);
    cost_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  return cost_us;
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * static_cast<double>(v.size())))];
}

TEST(PoseServerLoad, HundredMixedClientsGetEveryPoseNextToAStalledOneAndAFloodIsRefused) {
  PublishConfig config;
  config.tcp_port = config.json_port = config.websocket_port = 0;
  config.max_clients = kReaders + 1;  // the readers and the stalled client
  config.queue_depth = 64;            // ~1 s of slack for a reader thread the scheduler forgets
  config.send_buffer_bytes = 4096;    // so the stalled client overflows its queue within the run
  PoseServer server(config, make_hello(unrealego_skeleton(), "load test"));
  server.start();

  // Phase 1: one client, for the publisher's cost without load.
  std::vector<double> cost_alone;
  {
    auto one = PoseClient::connect("127.0.0.1", server.tcp_port(), 5s);
    std::thread reader([&] {
      for (uint64_t i = 0; i < kPoses; ++i)
        ASSERT_TRUE(one->read_pose(5s).ok());
    });
    cost_alone = publish_steadily(server, 1);
    reader.join();
  }
  server.publish_status(PipelineStatus{});  // the closed client's reset frees its slot
  ASSERT_TRUE(server.wait_for_clients_at_most(0, 5s));

  // Phase 2: a stalled client, then 100 readers of all three kinds, each on its own thread.
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket stalled(io);
  stalled.open(boost::asio::ip::tcp::v4());
  stalled.set_option(boost::asio::socket_base::receive_buffer_size(4096));
  stalled.connect({boost::asio::ip::make_address("127.0.0.1"), server.tcp_port()});

  const uint64_t first = 1000;
  std::vector<std::vector<uint64_t>> received(kReaders);
  std::atomic<int> connected{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> readers;
  for (int c = 0; c < kReaders; ++c) {
    readers.emplace_back([&, c] {
      auto& got = received[static_cast<size_t>(c)];
      const auto deadline = Clock::now() + 30s;
      if (c < kBinary + kJson) {
        auto client = PoseClient::connect(
            "127.0.0.1", c < kBinary ? server.tcp_port() : server.json_port(), 10s);
        ++connected;
        while (got.size() < kPoses && Clock::now() < deadline) {
          auto p = client->read_pose(10s);
          if (!p.ok()) return;
          if (p.value().sequence >= first) got.push_back(p.value().sequence);
        }
      } else {
        test::WsClient ws(server.websocket_port(), 10s);
        ++connected;
        std::string text;
        while (got.size() < kPoses && Clock::now() < deadline) {
          if (ws.read(text)) return;
          auto m = decode_server_json(text);
          if (!m.ok()) continue;
          if (const auto* p = std::get_if<PoseFrame>(&m.value()); p && p->sequence >= first)
            got.push_back(p->sequence);
        }
      }
    });
  }
  ASSERT_TRUE(server.wait_for_clients(kReaders + 1, 30s)) << server.client_count() << " clients";
  while (connected.load() < kReaders)
    std::this_thread::sleep_for(10ms);

  // The flood: connections beyond the limit get an error message and are closed.
  int refused = 0;
  for (int i = 0; i < 30; ++i) {
    try {
      PoseClient::connect("127.0.0.1", i % 2 ? server.tcp_port() : server.json_port(), 5s);
    } catch (const std::runtime_error& e) {
      if (std::string(e.what()).find("client_limit") != std::string::npos) ++refused;
    }
  }
  EXPECT_EQ(refused, 30);

  const size_t rss_before = resident_bytes();
  const std::vector<double> cost_loaded = publish_steadily(server, first);
  for (auto& t : readers)
    t.join();
  const size_t rss_after = resident_bytes();

  std::vector<uint64_t> want(kPoses);
  for (uint64_t i = 0; i < kPoses; ++i)
    want[i] = first + i;
  for (int c = 0; c < kReaders; ++c)
    EXPECT_EQ(received[static_cast<size_t>(c)], want) << "client " << c << " lost poses";
  const ServerStats stats = server.stats();
  EXPECT_GE(stats.refused, 30u);
  // The stall was real: exactly one client (the stalled one) lost poses, or, once its socket had
  // taken nothing for write_timeout_ms, was cut off.
  int dropping = 0;
  for (const ClientStats& c : stats.per_client)
    dropping += c.poses_dropped > 0 ? 1 : 0;
  EXPECT_EQ(dropping + static_cast<int>(stats.stalled), 1);
  // The stalled client's queue is bounded: memory does not grow with what it does not read.
  // (Not under ASan, whose quarantine keeps every freed block resident for a while.)
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_LT(rss_after, rss_before + (16u << 20)) << "RSS grew by " << (rss_after - rss_before);
#endif

  RecordProperty("publish_us_p50_1_client", static_cast<int>(percentile(cost_alone, 50)));
  RecordProperty("publish_us_p99_1_client", static_cast<int>(percentile(cost_alone, 99)));
  RecordProperty("publish_us_p50_101_clients", static_cast<int>(percentile(cost_loaded, 50)));
  RecordProperty("publish_us_p99_101_clients", static_cast<int>(percentile(cost_loaded, 99)));
  RecordProperty("rss_growth_kib",
                 static_cast<int>((rss_after - std::min(rss_after, rss_before)) / 1024));
}

}  // namespace
}  // namespace ego3dpose::publish
