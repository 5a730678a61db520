#include <functional>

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

TEST(PublishConfig, LoadsEveryKeyAndPrintsItBack) {
  const PublishConfig config = load(
      "bind_address: 0.0.0.0\ntcp_enabled: false\ntcp_port: 9000\njson_port: 9001\n"
      "websocket_port: 9002\nmax_clients: 100\nqueue_depth: 3\ndrain_timeout_ms: 50\n"
      "handshake_timeout_ms: 1000\nsend_buffer_bytes: 0\n");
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
