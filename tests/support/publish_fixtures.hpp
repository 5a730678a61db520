#pragma once
// What the pose-server tests share: a server on ports the kernel picks, and the hello it sends.

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/publish/publish_config.hpp>
#include <ego3dpose/publish/wire.hpp>

namespace ego3dpose::test {

// The default publish settings with every server on a free port (the bound ones are read back
// from PoseServer).
inline publish::PublishConfig any_port_config() {
  publish::PublishConfig config;
  config.tcp_port = 0;
  config.json_port = 0;
  config.websocket_port = 0;
  return config;
}

inline publish::HelloMessage test_hello() {
  return publish::make_hello(unrealego_skeleton(), "ego3dpose test");
}

}  // namespace ego3dpose::test
