#include <cstdlib>
#include <cstring>

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/systemd_notify.hpp>

namespace ego3dpose::pipeline {

SystemdNotifier::SystemdNotifier() {
  const char* socket_path = std::getenv("NOTIFY_SOCKET");
  if (socket_path && *socket_path && (socket_path[0] == '/' || socket_path[0] == '@')) {
    address_ = socket_path;
    if (address_.size() < sizeof(sockaddr_un::sun_path)) {
      fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    } else {
      log::get("pipeline")->warn("NOTIFY_SOCKET '{}' is too long; not notifying systemd", address_);
    }
  }
  const char* usec = std::getenv("WATCHDOG_USEC");
  const char* pid = std::getenv("WATCHDOG_PID");
  const bool for_us = !pid || std::strtol(pid, nullptr, 10) == static_cast<long>(::getpid());
  if (usec && for_us) {
    const long long value = std::strtoll(usec, nullptr, 10);
    if (value > 0) watchdog_interval_ns_ = value * 1000 / 2;
  }
}

SystemdNotifier::~SystemdNotifier() {
  if (fd_ >= 0) ::close(fd_);
}

bool SystemdNotifier::send(const std::string& message) {
  if (fd_ < 0) return false;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, address_.data(), address_.size());
  if (addr.sun_path[0] == '@') addr.sun_path[0] = '\0';  // abstract namespace
  const auto len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + address_.size());
  // Never blocks: a service manager that is slow to read (its queue full) costs a status line,
  // not a stalled processing loop (the watchdog would then kill a healthy daemon).
  const ssize_t sent = ::sendto(fd_, message.data(), message.size(), MSG_NOSIGNAL | MSG_DONTWAIT,
                                reinterpret_cast<const sockaddr*>(&addr), len);
  return sent == static_cast<ssize_t>(message.size());
}

bool SystemdNotifier::ready(const std::string& status_text) {
  return send(status_text.empty() ? "READY=1" : "READY=1\nSTATUS=" + status_text);
}

bool SystemdNotifier::status(const std::string& text) {
  return send("STATUS=" + text);
}

bool SystemdNotifier::watchdog(int64_t now_ns) {
  if (watchdog_interval_ns_ == 0 || now_ns - last_watchdog_ns_ < watchdog_interval_ns_) {
    return false;
  }
  last_watchdog_ns_ = now_ns;
  return send("WATCHDOG=1");
}

bool SystemdNotifier::reloading(int64_t monotonic_now_ns) {
  return send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(monotonic_now_ns / 1000));
}

bool SystemdNotifier::stopping() {
  return send("STOPPING=1");
}

}  // namespace ego3dpose::pipeline
