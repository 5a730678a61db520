#pragma once
// A free loopback port: bound, read, released. For servers started right after on "a port nobody
// uses" (tests, `ego3dpose soak`); another process could take it in between, so not for services.

#include <cstdint>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

namespace ego3dpose::publish {

// `type`: SOCK_STREAM (TCP) or SOCK_DGRAM (UDP).
inline uint16_t free_loopback_port(int type = SOCK_STREAM) {
  const int fd = ::socket(AF_INET, type, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

}  // namespace ego3dpose::publish
