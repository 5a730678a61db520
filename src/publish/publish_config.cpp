#include <boost/asio/ip/address.hpp>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/publish/publish_config.hpp>

namespace ego3dpose::publish {
namespace {

void check_port(ConfigReader& reader, const std::string& key, int port) {
  reader.check(port >= 0 && port <= 65535, key, "must be a TCP port 0..65535 (0 = any free port)");
}

}  // namespace

void PublishConfig::load(ConfigReader& reader) {
  reader.get("bind_address", bind_address);
  boost::system::error_code ec;
  boost::asio::ip::make_address(bind_address, ec);
  reader.check(
      !ec, "bind_address",
      "must be an IPv4 or IPv6 address such as 127.0.0.1 or 0.0.0.0, got '" + bind_address + "'");
  reader.get("tcp_enabled", tcp_enabled);
  reader.get("tcp_port", tcp_port);
  check_port(reader, "tcp_port", tcp_port);
  reader.get("json_enabled", json_enabled);
  reader.get("json_port", json_port);
  check_port(reader, "json_port", json_port);
  reader.get("websocket_enabled", websocket_enabled);
  reader.get("websocket_port", websocket_port);
  check_port(reader, "websocket_port", websocket_port);
  reader.get("max_clients", max_clients);
  reader.check(max_clients >= 1 && max_clients <= 10000, "max_clients", "must be 1..10000");
  reader.get("max_clients_per_address", max_clients_per_address);
  reader.check(max_clients_per_address >= 0 && max_clients_per_address <= 10000,
               "max_clients_per_address", "must be 0 (no limit) ..10000");
  reader.get("reserved_clients_per_port", reserved_clients_per_port);
  const int ports = static_cast<int>(tcp_enabled) + static_cast<int>(json_enabled) +
                    static_cast<int>(websocket_enabled);
  reader.check(reserved_clients_per_port >= 0 && reserved_clients_per_port * ports <= max_clients,
               "reserved_clients_per_port",
               "must be 0.. max_clients / enabled ports (" + std::to_string(max_clients) + " / " +
                   std::to_string(ports) + "): each enabled port keeps this many of max_clients");
  reader.get("queue_depth", queue_depth);
  reader.check(queue_depth >= 1 && queue_depth <= 4096, "queue_depth", "must be 1..4096 poses");
  reader.get("drain_timeout_ms", drain_timeout_ms);
  reader.check(drain_timeout_ms >= 0 && drain_timeout_ms <= 60000, "drain_timeout_ms",
               "must be 0..60000 ms");
  reader.get("handshake_timeout_ms", handshake_timeout_ms);
  reader.check(handshake_timeout_ms >= 100 && handshake_timeout_ms <= 600000,
               "handshake_timeout_ms", "must be 100..600000 ms");
  reader.get("max_pending_requests", max_pending_requests);
  reader.check(max_pending_requests >= 1 && max_pending_requests <= 10000, "max_pending_requests",
               "must be 1..10000");
  reader.get("max_pending_requests_per_address", max_pending_requests_per_address);
  reader.check(max_pending_requests_per_address >= 1 &&
                   max_pending_requests_per_address <= max_pending_requests,
               "max_pending_requests_per_address", "must be 1..max_pending_requests");
  reader.get("write_timeout_ms", write_timeout_ms);
  reader.check(write_timeout_ms == 0 || (write_timeout_ms >= 100 && write_timeout_ms <= 600000),
               "write_timeout_ms", "must be 0 (never) or 100..600000 ms");
  reader.get("send_buffer_bytes", send_buffer_bytes);
  reader.check(
      send_buffer_bytes == 0 || (send_buffer_bytes >= 4096 && send_buffer_bytes <= (64 << 20)),
      "send_buffer_bytes", "must be 0 (system default) or 4096..67108864 bytes");
  reader.get("viewer_enabled", viewer_enabled);
  reader.get("viewer_root", viewer_root);
  reader.get("allowed_origins", allowed_origins);
  for (const std::string& origin : allowed_origins) {
    reader.check(
        origin == "*" || origin.rfind("http://", 0) == 0 || origin.rfind("https://", 0) == 0,
        "allowed_origins",
        "entries must be \"*\" or origins like http://host:port, got '" + origin + "'");
  }
  reader.get("preview_rate_hz", preview_rate_hz);
  reader.check(preview_rate_hz >= 0.0f && preview_rate_hz <= 60.0f, "preview_rate_hz",
               "must be 0..60 frames per second (0 = no preview frames)");
  // Two enabled servers on one fixed port would fail at start with a less helpful message.
  const auto clash = [&](bool a, int pa, bool b, int pb) { return a && b && pa != 0 && pa == pb; };
  reader.check(!clash(tcp_enabled, tcp_port, json_enabled, json_port), "json_port",
               "must differ from tcp_port");
  reader.check(!clash(tcp_enabled, tcp_port, websocket_enabled, websocket_port), "websocket_port",
               "must differ from tcp_port");
  reader.check(!clash(json_enabled, json_port, websocket_enabled, websocket_port), "websocket_port",
               "must differ from json_port");
}

YAML::Node PublishConfig::to_yaml() const {
  YAML::Node node;
  node["bind_address"] = bind_address;
  node["tcp_enabled"] = tcp_enabled;
  node["tcp_port"] = tcp_port;
  node["json_enabled"] = json_enabled;
  node["json_port"] = json_port;
  node["websocket_enabled"] = websocket_enabled;
  node["websocket_port"] = websocket_port;
  node["max_clients"] = max_clients;
  node["max_clients_per_address"] = max_clients_per_address;
  node["reserved_clients_per_port"] = reserved_clients_per_port;
  node["queue_depth"] = queue_depth;
  node["drain_timeout_ms"] = drain_timeout_ms;
  node["handshake_timeout_ms"] = handshake_timeout_ms;
  node["max_pending_requests"] = max_pending_requests;
  node["max_pending_requests_per_address"] = max_pending_requests_per_address;
  node["write_timeout_ms"] = write_timeout_ms;
  node["send_buffer_bytes"] = send_buffer_bytes;
  node["viewer_enabled"] = viewer_enabled;
  node["viewer_root"] = viewer_root;
  node["preview_rate_hz"] = preview_rate_hz;
  node["allowed_origins"] = allowed_origins;
  return node;
}

}  // namespace ego3dpose::publish
