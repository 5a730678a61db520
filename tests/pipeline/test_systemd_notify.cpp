#include <ego3dpose/pipeline/systemd_notify.hpp>

#include <cstdlib>

#include <gtest/gtest.h>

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
