#pragma once
// Loopback ports for servers under test.

#include <cstdint>
#include <vector>

#include <sys/socket.h>

#include <ego3dpose/publish/ports.hpp>

namespace ego3dpose::test {

// `type`: SOCK_STREAM (TCP) or SOCK_DGRAM (UDP).
inline uint16_t free_port(int type = SOCK_STREAM) {
  return publish::free_loopback_port(type);
}

// `count` ports that differ from each other, for a server listening on several at once.
inline std::vector<uint16_t> free_ports(int count, int type = SOCK_STREAM) {
  return publish::free_loopback_ports(count, type);
}

}  // namespace ego3dpose::test
