// With VMC on, the daemon's per-pose path still allocates nothing once warm: VmcSender solves the
// bone rotations in fixed-size Eigen values and encodes the datagrams into buffers it reuses.
// Checked by counting every operator new in this process while poses are sent.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <ego3dpose/publish/vmc.hpp>

#include "support/count_allocations.hpp"
#include "support/ports.hpp"

namespace ego3dpose::publish {
namespace {

TEST(VmcAllocations, SendingAPoseAllocatesNothingOnceWarm) {
  // A bound UDP socket, so the datagrams are delivered rather than refused.
  const uint16_t port = test::free_port(SOCK_DGRAM);
  const int receiver = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(receiver, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(receiver, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0);
  const int big = 8 << 20;
  ::setsockopt(receiver, SOL_SOCKET, SO_RCVBUF, &big, sizeof big);

  for (const bool bundle : {true, false}) {
    VmcConfig config;
    config.port = port;
    config.bundle = bundle;
    VmcSender sender(config, avatar_from_camera(Eigen::Matrix3d::Identity()));
    PoseFrame pose;
    for (size_t i = 0; i < pose.joints_m.size(); ++i)
      pose.joints_m[i] = 0.05f * static_cast<float>(i % 7) - 0.1f * static_cast<float>(i % 3);
    pose.valid = true;
    pose.times.capture_ns = 1'000'000'000;
    sender.send(pose);  // warm-up: the buffers grow to their size here
    test::g_allocations = 0;
    test::g_counting = true;
    for (int f = 0; f < 200; ++f) {
      pose.times.capture_ns += 33'333'333;
      pose.joints_m[0] += 0.001f;
      sender.send(pose);
    }
    test::g_counting = false;
    EXPECT_EQ(test::g_allocations.load(), 0u) << (bundle ? "bundled" : "one datagram per message");
    EXPECT_GT(sender.datagrams_sent(), 200u);
    EXPECT_EQ(sender.datagrams_dropped(), 0u);
  }
  ::close(receiver);
}

}  // namespace
}  // namespace ego3dpose::publish
