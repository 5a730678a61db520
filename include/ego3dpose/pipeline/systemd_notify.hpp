#pragma once
// systemd's readiness protocol (sd_notify): one datagram to $NOTIFY_SOCKET per message.
// Implemented directly rather than through libsystemd, as systemd's developers recommend for
// services: the protocol is a single sendto() and this keeps the daemon's dependencies small.
// Outside systemd (no NOTIFY_SOCKET) every call is a cheap no-op.
//
// Thread contract: thread-safe (each call is one independent datagram).

#include <cstdint>
#include <string>

namespace ego3dpose::pipeline {

class SystemdNotifier {
 public:
  // Reads NOTIFY_SOCKET and WATCHDOG_USEC/WATCHDOG_PID from the environment.
  SystemdNotifier();
  ~SystemdNotifier();
  SystemdNotifier(const SystemdNotifier&) = delete;
  SystemdNotifier& operator=(const SystemdNotifier&) = delete;

  bool enabled() const { return fd_ >= 0; }
  // 0 when systemd asked for no watchdog; else the interval to ping at (half of WatchdogSec).
  int64_t watchdog_interval_ns() const { return watchdog_interval_ns_; }

  bool ready(const std::string& status = "");
  bool status(const std::string& text);
  // Pings at most once per watchdog interval, so it can be called from every loop iteration.
  bool watchdog(int64_t now_ns);
  bool reloading(int64_t monotonic_now_ns);
  bool stopping();
  // Sends raw "KEY=value\n..." text; false when not under systemd or the send failed.
  bool send(const std::string& message);

 private:
  int fd_ = -1;
  std::string address_;
  int64_t watchdog_interval_ns_ = 0;
  int64_t last_watchdog_ns_ = 0;
};

}  // namespace ego3dpose::pipeline
