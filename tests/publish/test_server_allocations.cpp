// What the pose server allocates per pose, counted while poses flow to real clients on loopback
// (docs/performance.md "No allocation per frame" states the figures): each pose is encoded once
// into one shared message, whatever the number of clients. The clients here read with recv()
// into a fixed buffer, so every allocation counted is the server's.
#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <ego3dpose/publish/pose_server.hpp>
#include <ego3dpose/publish/wire.hpp>

#include "support/count_allocations.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;

#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
constexpr auto kPoseGap = 3ms;  // the io thread is several times slower under a sanitizer
#else
constexpr auto kPoseGap = 1ms;
#endif

// A client that connects and reads whatever arrives until the server closes.
class RawReader {
 public:
  explicit RawReader(uint16_t port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd_ < 0 ||
        ::connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
      throw std::runtime_error("connect to the test server failed");
    }
    thread_ = std::thread([this] {
      std::array<char, 65536> buffer{};
      for (;;) {
        const ssize_t n = ::recv(fd_, buffer.data(), buffer.size(), 0);
        if (n <= 0) return;
        bytes_.fetch_add(static_cast<uint64_t>(n));
      }
    });
  }
  ~RawReader() {
    ::shutdown(fd_, SHUT_RDWR);
    thread_.join();
    ::close(fd_);
  }
  RawReader(const RawReader&) = delete;
  RawReader& operator=(const RawReader&) = delete;
  uint64_t bytes() const { return bytes_.load(); }

 private:
  int fd_ = -1;
  std::atomic<uint64_t> bytes_{0};
  std::thread thread_;
};

std::vector<std::shared_ptr<const PoseFrame>> make_poses(size_t count) {
  std::vector<std::shared_ptr<const PoseFrame>> poses;
  for (size_t s = 0; s < count; ++s) {
    auto p = std::make_shared<PoseFrame>();
    p->sequence = s;
    p->times.capture_ns = 1'000'000'000 + static_cast<int64_t>(s) * 33'333'333;
    p->times.inferred_ns = p->times.capture_ns + 20'000'000;
    for (size_t i = 0; i < p->joints_m.size(); ++i)
      p->joints_m[i] = 0.01f * static_cast<float>((s + i) % 97) - 0.3f;
    p->limb_directions.fill(0.5f);
    p->valid = true;
    p->confidence = 0.75f;
    poses.push_back(std::move(p));
  }
  return poses;
}

// Allocations of the server's threads per pose with `binary` TCP clients and `json` JSON-lines
// clients reading, once warm.
double allocations_per_pose(int binary, int json) {
  PublishConfig config;
  config.tcp_port = 0;
  config.json_port = 0;
  config.websocket_port = 0;
  PoseServer server(config, make_hello(unrealego_skeleton(), "allocation test"));
  server.start();
  std::vector<std::unique_ptr<RawReader>> readers;
  for (int i = 0; i < binary; ++i)
    readers.push_back(std::make_unique<RawReader>(server.tcp_port()));
  for (int i = 0; i < json; ++i)
    readers.push_back(std::make_unique<RawReader>(server.json_port()));
  if (!server.wait_for_clients(static_cast<uint32_t>(binary + json), 5s)) return -1.0;
  constexpr size_t kWarm = 100;
  constexpr size_t kCounted = 400;
  const auto poses = make_poses(kWarm + kCounted);
  for (size_t s = 0; s < kWarm; ++s) {
    server.publish(poses[s]);
    std::this_thread::sleep_for(kPoseGap);
  }
  std::this_thread::sleep_for(50ms);
  test::g_allocations = 0;
  test::g_counting = true;
  for (size_t s = kWarm; s < poses.size(); ++s) {
    server.publish(poses[s]);
    std::this_thread::sleep_for(kPoseGap);  // each pose written before the next: none dropped
  }
  std::this_thread::sleep_for(50ms);
  test::g_counting = false;
  const ServerStats stats = server.stats();
  for (const ClientStats& c : stats.per_client) {
    EXPECT_EQ(c.poses_sent, kWarm + kCounted) << c.peer;
    EXPECT_EQ(c.poses_dropped, 0u) << c.peer;
  }
  for (const auto& r : readers)
    EXPECT_GT(r->bytes(), 0u);
  return static_cast<double>(test::g_allocations.load()) / static_cast<double>(kCounted);
}

TEST(ServerAllocations, EachPoseIsEncodedOnceForAllClients) {
  // What one pose's encodings cost on their own: the lower bound for the server's path.
  const auto pose = make_poses(1).front();
  test::g_allocations = 0;
  test::g_counting = true;
  const std::string binary = encode_binary(*pose);
  const std::string json = encode_json(*pose);
  test::g_counting = false;
  const auto encodings = static_cast<double>(test::g_allocations.load());
  ASSERT_FALSE(binary.empty());
  ASSERT_FALSE(json.empty());

  const double one = allocations_per_pose(1, 0);
  const double six = allocations_per_pose(3, 3);
  std::printf("allocations per pose: encodings alone %.0f, server with 1 client %.2f, with 6 %.2f\n",
              encodings, one, six);
  ASSERT_GE(one, 0.0) << "clients did not connect";
  ASSERT_GE(six, 0.0) << "clients did not connect";
  // Per pose: its encodings, the one shared message that holds them (make_shared) and the
  // hand-off to the io thread (asio::post from the publishing thread), plus at most one per
  // client: Asio's write operation, which its per-thread cache of two recycles for one or two
  // clients but not for more. A little slack for a queue block now and then.
  EXPECT_GE(one, encodings + 1.0);  // + 2 measured; the hand-off may take several at once
  EXPECT_LE(one, encodings + 2.0 + 0.1);
  EXPECT_LE(six, encodings + 2.0 + 6.0 + 0.2);
}

}  // namespace
}  // namespace ego3dpose::publish
