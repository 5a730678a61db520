#pragma once
// Loopback ports for servers under test.

#include <cstdint>

#include <sys/socket.h>

#include <ego3dpose/publish/ports.hpp>

namespace ego3dpose::test {

// `type`: SOCK_STREAM (TCP) or SOCK_DGRAM (UDP).
inline uint16_t free_port(int type = SOCK_STREAM) {
  return publish::free_loopback_port(type);
}

}  // namespace ego3dpose::test
