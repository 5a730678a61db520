#pragma once
// Free loopback ports: bound, read, released. For servers started right after on "a port nobody
// uses" (tests, `ego3dpose soak`); another process could take one in between, so not for services.

#include <cstdint>
#include <vector>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

namespace ego3dpose::publish {

// `count` distinct ports. All sockets stay bound until every port is read: asked one at a time,
// the kernel may hand the same just-released port out twice. `type`: SOCK_STREAM or SOCK_DGRAM.
inline std::vector<uint16_t> free_loopback_ports(int count, int type = SOCK_STREAM) {
  std::vector<int> fds;
  std::vector<uint16_t> ports;
  for (int i = 0; i < count; ++i) {
    const int fd = ::socket(AF_INET, type, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
    socklen_t len = sizeof(addr);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
    fds.push_back(fd);
    ports.push_back(ntohs(addr.sin_port));
  }
  for (const int fd : fds)
    ::close(fd);
  return ports;
}

inline uint16_t free_loopback_port(int type = SOCK_STREAM) {
  return free_loopback_ports(1, type)[0];
}

}  // namespace ego3dpose::publish
