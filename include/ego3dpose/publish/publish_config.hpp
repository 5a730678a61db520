#pragma once
// Settings of the pose publishers (the `publish` section of config/ego3dpose.yaml).

#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::publish {

struct PublishConfig {
  // Loopback by default: poses of a person's body are not for the whole network unless asked.
  std::string bind_address = "127.0.0.1";
  bool tcp_enabled = true;   // binary protocol
  int tcp_port = 7450;       // 0 = any free port (tests)
  bool json_enabled = true;  // JSON lines, for `nc`
  int json_port = 7451;
  bool websocket_enabled = true;  // JSON text frames, for browsers
  int websocket_port = 7452;
  int max_clients = 16;             // over all three servers; more are refused with a message
  int queue_depth = 8;              // poses queued per client before the oldest is dropped
  int drain_timeout_ms = 500;       // stop(): time clients get to receive what is queued
  int handshake_timeout_ms = 5000;  // WebSocket upgrade
  // SO_SNDBUF of client sockets (0 = the system default, which grows to megabytes): kept small
  // so a slow client's backlog sits in our newest-wins queue, not as seconds of stale poses in
  // the kernel.
  int send_buffer_bytes = 32768;
  // The viewer page (viewer/), served over HTTP on the WebSocket port: `viewer_root` is the
  // folder of its bundle; empty: the daemon looks next to its executable
  // (<bin>/../share/ego3dpose/viewer, where the build and `cmake --install` put it).
  bool viewer_enabled = true;
  std::string viewer_root;
  // At most this many preview frames (both input images as JPEG, with the 2D joints) per second
  // to each viewer that subscribes to them; 0 = none.
  float preview_rate_hz = 10.0f;
  // Browser pages allowed to open the WebSocket stream, by their Origin ("http://host:port"),
  // besides the viewer page this port serves itself (an Origin equal to the request's Host, when
  // that host is an IP address or "localhost", so DNS rebinding cannot pass for it). Clients
  // that send no Origin (every non-browser client) are not affected. "*" allows any page.
  std::vector<std::string> allowed_origins;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

}  // namespace ego3dpose::publish
