#include <chrono>
#include <cstdlib>
#include <future>
#include <string>

#include <gtest/gtest.h>

#include <ego3dpose/pipeline/systemd_notify.hpp>

#include "support/fake_systemd.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::pipeline {
namespace {

using test::FakeSystemd;

TEST(SystemdNotifier, SendsTheProtocolDatagrams) {
  test::TempDir dir;
  const std::string path = dir.file("notify.sock");
  FakeSystemd systemd(path);
  ::setenv("NOTIFY_SOCKET", path.c_str(), 1);
  ::setenv("WATCHDOG_USEC", "4000000", 1);
  ::unsetenv("WATCHDOG_PID");
  SystemdNotifier notifier;
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ASSERT_TRUE(notifier.enabled());
  EXPECT_EQ(notifier.watchdog_interval_ns(), 2'000'000'000);  // half of WatchdogSec

  EXPECT_TRUE(notifier.ready("model loaded"));
  EXPECT_EQ(systemd.receive(), "READY=1\nSTATUS=model loaded");
  EXPECT_TRUE(notifier.status("30.0 fps, p99 41 ms"));
  EXPECT_EQ(systemd.receive(), "STATUS=30.0 fps, p99 41 ms");
  // Watchdog pings are rate-limited to the interval.
  EXPECT_TRUE(notifier.watchdog(10'000'000'000));
  EXPECT_FALSE(notifier.watchdog(11'000'000'000));
  EXPECT_TRUE(notifier.watchdog(12'000'000'001));
  EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
  EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
  EXPECT_TRUE(notifier.reloading(5'000'000'000));
  EXPECT_EQ(systemd.receive(), "RELOADING=1\nMONOTONIC_USEC=5000000");
  EXPECT_TRUE(notifier.stopping());
  EXPECT_EQ(systemd.receive(), "STOPPING=1");
}

// Regression: a full notify queue (a service manager slow to read) blocked sendto() and with it
// the processing loop that sends STATUS= and WATCHDOG=1.
TEST(SystemdNotifier, NeverBlocksOnAServiceManagerThatDoesNotRead) {
  test::TempDir dir;
  const std::string path = dir.file("notify.sock");
  FakeSystemd systemd(path);  // never reads in this test
  ::setenv("NOTIFY_SOCKET", path.c_str(), 1);
  SystemdNotifier notifier;
  ::unsetenv("NOTIFY_SOCKET");
  auto sending = std::async(std::launch::async, [&] {
    int refused = 0;
    for (int i = 0; i < 5000; ++i)
      refused += notifier.status(std::string(200, 's')) ? 0 : 1;
    return refused;
  });
  ASSERT_EQ(sending.wait_for(std::chrono::seconds(10)), std::future_status::ready)
      << "status() blocked on the full queue";
  EXPECT_GT(sending.get(), 0) << "the queue should have filled (the test would prove nothing)";
  EXPECT_EQ(systemd.receive(), "STATUS=" + std::string(200, 's'));
}

TEST(SystemdNotifier, IsANoOpOutsideSystemd) {
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  SystemdNotifier notifier;
  EXPECT_FALSE(notifier.enabled());
  EXPECT_EQ(notifier.watchdog_interval_ns(), 0);
  EXPECT_FALSE(notifier.ready());
  EXPECT_FALSE(notifier.watchdog(1'000'000'000'000));
}

TEST(SystemdNotifier, IgnoresAWatchdogMeantForAnotherProcess) {
  ::setenv("WATCHDOG_USEC", "4000000", 1);
  ::setenv("WATCHDOG_PID", "1", 1);
  SystemdNotifier notifier;
  ::unsetenv("WATCHDOG_USEC");
  ::unsetenv("WATCHDOG_PID");
  EXPECT_EQ(notifier.watchdog_interval_ns(), 0);
}

}  // namespace
}  // namespace ego3dpose::pipeline
