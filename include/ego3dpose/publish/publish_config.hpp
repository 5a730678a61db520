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
  int max_clients = 16;  // over all three servers; more are refused with a message
  // One remote host's share of max_clients (0 = no limit). An IPv6 host is counted by its /64.
  // This machine's own processes (from 127.0.0.1 or ::1) are not limited by it: they all share
  // that one address, and a local user running many clients raises only max_clients.
  int max_clients_per_address = 8;
  // Slots of max_clients that each enabled port keeps for its own clients, so a flood on one
  // port (or many viewers) cannot starve the others.
  int reserved_clients_per_port = 4;
  int queue_depth = 8;         // poses queued per client before the oldest is dropped
  int drain_timeout_ms = 500;  // stop(): time clients get to receive what is queued
  // A request on the WebSocket port (an upgrade or a viewer file) must be complete within this;
  // until it is, it holds no client slot but one of max_pending_requests.
  int handshake_timeout_ms = 3000;
  int max_pending_requests = 64;  // over all hosts; beyond, the oldest pending one is cut off
  int max_pending_requests_per_address = 16;  // one host's share of them
  // A client whose socket takes no byte for this long while a message waits is cut off (0 = never):
  // a socket that is never read would otherwise hold its slot for ever.
  int write_timeout_ms = 2000;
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
