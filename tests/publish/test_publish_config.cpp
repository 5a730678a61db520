#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/publish/publish_config.hpp>

namespace ego3dpose::publish {
namespace {

PublishConfig load(const std::string& yaml) {
  ConfigReader reader = ConfigReader::from_string(yaml, "publish.yaml");
  PublishConfig config;
  config.load(reader);
  return config;
}

std::string error_of(const std::string& yaml) {
  try {
    load(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PublishConfig, DefaultsServeLoopbackOnly) {
  const PublishConfig config = load("{}");
  EXPECT_EQ(config.bind_address, "127.0.0.1");
  EXPECT_TRUE(config.tcp_enabled && config.json_enabled && config.websocket_enabled);
  EXPECT_EQ(config.tcp_port, 7450);
  EXPECT_EQ(config.json_port, 7451);
  EXPECT_EQ(config.websocket_port, 7452);
}

TEST(PublishConfig, TheClientSlotDefaultsAreTheDocumentedOnes) {
  // docs/protocol.md "Client slots" and config/ego3dpose.yaml say these.
  const PublishConfig config = load("{}");
  EXPECT_EQ(config.max_clients, 16);
  EXPECT_EQ(config.max_clients_per_address, 8);
  EXPECT_EQ(config.reserved_clients_per_port, 4);
  EXPECT_EQ(config.write_timeout_ms, 2000);
  EXPECT_EQ(config.handshake_timeout_ms, 3000);
  EXPECT_EQ(config.max_pending_requests, 64);
  EXPECT_EQ(config.max_pending_requests_per_address, 16);
  const PublishConfig shipped = [] {
    ConfigReader reader =
        ConfigReader::from_file(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/ego3dpose.yaml");
    ConfigReader section = reader.child("publish");
    PublishConfig c;
    c.load(section);
    return c;
  }();
  EXPECT_EQ(shipped.max_clients_per_address, config.max_clients_per_address);
  EXPECT_EQ(shipped.reserved_clients_per_port, config.reserved_clients_per_port);
  EXPECT_EQ(shipped.write_timeout_ms, config.write_timeout_ms);
  EXPECT_EQ(shipped.handshake_timeout_ms, config.handshake_timeout_ms);
  EXPECT_EQ(shipped.max_pending_requests, config.max_pending_requests);
  EXPECT_EQ(shipped.max_pending_requests_per_address, config.max_pending_requests_per_address);
}

TEST(PublishConfig, ClientSlotKeysAreCheckedAgainstEachOther) {
  EXPECT_NE(
      error_of("max_clients: 6\nreserved_clients_per_port: 3").find("reserved_clients_per_port"),
      std::string::npos)
      << "3 ports x 3 slots are more than 6";
  EXPECT_EQ(error_of("max_clients: 6\nreserved_clients_per_port: 3\ntcp_enabled: false"), "");
  EXPECT_NE(error_of("max_pending_requests: 8\nmax_pending_requests_per_address: 9")
                .find("max_pending_requests_per_address"),
            std::string::npos);
  EXPECT_NE(error_of("write_timeout_ms: 50").find("write_timeout_ms"), std::string::npos);
  EXPECT_EQ(error_of("write_timeout_ms: 0"), "") << "0 = never";
  EXPECT_NE(error_of("max_clients_per_address: -1").find("max_clients_per_address"),
            std::string::npos);
}

TEST(PublishConfig, LoadsEveryKeyAndPrintsItBack) {
  const PublishConfig config = load(
      "bind_address: 0.0.0.0\ntcp_enabled: false\ntcp_port: 9000\njson_port: 9001\n"
      "websocket_port: 9002\nmax_clients: 100\nqueue_depth: 3\ndrain_timeout_ms: 50\n"
      "handshake_timeout_ms: 1000\nsend_buffer_bytes: 0\nmax_clients_per_address: 3\n"
      "reserved_clients_per_port: 5\nmax_pending_requests: 10\n"
      "max_pending_requests_per_address: 2\nwrite_timeout_ms: 750\n");
  EXPECT_EQ(config.bind_address, "0.0.0.0");
  EXPECT_FALSE(config.tcp_enabled);
  EXPECT_EQ(config.max_clients, 100);
  EXPECT_EQ(config.queue_depth, 3);
  EXPECT_EQ(config.send_buffer_bytes, 0);
  // The printed effective config loads back to the same values.
  YAML::Emitter out;
  out << config.to_yaml();
  const PublishConfig again = load(out.c_str());
  EXPECT_EQ(again.bind_address, config.bind_address);
  EXPECT_EQ(again.tcp_enabled, config.tcp_enabled);
  EXPECT_EQ(again.tcp_port, config.tcp_port);
  EXPECT_EQ(again.json_port, config.json_port);
  EXPECT_EQ(again.websocket_port, config.websocket_port);
  EXPECT_EQ(again.max_clients, config.max_clients);
  EXPECT_EQ(again.queue_depth, config.queue_depth);
  EXPECT_EQ(again.drain_timeout_ms, config.drain_timeout_ms);
  EXPECT_EQ(again.handshake_timeout_ms, config.handshake_timeout_ms);
  EXPECT_EQ(again.send_buffer_bytes, config.send_buffer_bytes);
  EXPECT_EQ(config.max_clients_per_address, 3);
  EXPECT_EQ(config.write_timeout_ms, 750);
  EXPECT_EQ(again.max_clients_per_address, config.max_clients_per_address);
  EXPECT_EQ(again.reserved_clients_per_port, config.reserved_clients_per_port);
  EXPECT_EQ(again.max_pending_requests, config.max_pending_requests);
  EXPECT_EQ(again.max_pending_requests_per_address, config.max_pending_requests_per_address);
  EXPECT_EQ(again.write_timeout_ms, config.write_timeout_ms);
}

TEST(PublishConfig, BadValuesNameTheKey) {
  EXPECT_NE(error_of("tcp_port: 70000").find("tcp_port"), std::string::npos);
  EXPECT_NE(error_of("bind_address: localhost:80").find("bind_address"), std::string::npos);
  EXPECT_NE(error_of("max_clients: 0").find("max_clients"), std::string::npos);
  EXPECT_NE(error_of("queue_depth: 0").find("queue_depth"), std::string::npos);
  EXPECT_NE(error_of("send_buffer_bytes: 100").find("send_buffer_bytes"), std::string::npos);
  EXPECT_NE(error_of("json_port: 7450").find("must differ from tcp_port"), std::string::npos);
  EXPECT_EQ(error_of("json_port: 7450\ntcp_enabled: false"), "")
      << "a disabled server frees its port";
}

}  // namespace
}  // namespace ego3dpose::publish
