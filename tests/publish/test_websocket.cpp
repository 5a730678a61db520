// The WebSocket server, read with Beast's client side over loopback.

#include <chrono>
#include <future>
#include <optional>
#include <string>

#include <sys/socket.h>
#include <sys/time.h>

#include <ego3dpose/publish/pose_server.hpp>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>

#include <ego3dpose/publish/client.hpp>

#include "support/ws_client.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

constexpr auto kTimeout = 5s;

PublishConfig test_config() {
  PublishConfig config;
  config.tcp_port = 0;
  config.json_port = 0;
  config.websocket_port = 0;
  config.queue_depth = 256;
  return config;
}

HelloMessage test_hello() {
  return make_hello(unrealego_skeleton(), "ego3dpose test");
}

std::shared_ptr<const PoseFrame> make_pose(uint64_t seq) {
  auto p = std::make_shared<PoseFrame>();
  p->sequence = seq;
  p->times.capture_ns = 7'000'000'000 + static_cast<int64_t>(seq) * 16'666'667;
  p->times.inferred_ns = p->times.capture_ns + 15'000'000;
  p->times.published_ns = p->times.capture_ns + 16'000'000;
  for (size_t i = 0; i < p->joints_m.size(); ++i) {
    p->joints_m[i] = static_cast<float>(seq) * 0.25f - static_cast<float>(i) * 0.03125f;
  }
  p->limb_directions.fill(0.75f);
  p->valid = seq % 2 == 0;
  p->confidence = 0.875f;
  return p;
}

using test::WsClient;

ServerMessage decode_json_or_fail(const std::string& text) {
  const auto decoded = decode_server_json(text);
  if (!decoded.ok()) throw std::runtime_error(decoded.error() + ": " + text);
  return decoded.value();
}

TEST(WebSocketServer, ClientGetsHelloThenEveryPoseInOrderAsJsonText) {
  PoseServer server(test_config(), test_hello());
  server.start();
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  EXPECT_FALSE(client.got_binary());
  EXPECT_NE(text.back(), '\n') << "a WebSocket message needs no line ending";
  const ServerMessage hello = decode_json_or_fail(text);
  ASSERT_TRUE(std::holds_alternative<HelloMessage>(hello));
  EXPECT_TRUE(std::get<HelloMessage>(hello) == test_hello());

  constexpr uint64_t kPoses = 200;
  for (uint64_t i = 0; i < kPoses; ++i)
    server.publish(make_pose(i));
  for (uint64_t i = 0; i < kPoses; ++i) {
    ASSERT_FALSE(client.read(text)) << "pose " << i;
    const ServerMessage message = decode_json_or_fail(text);
    ASSERT_TRUE(std::holds_alternative<PoseFrame>(message)) << text;
    const PoseFrame& got = std::get<PoseFrame>(message);
    const auto want = make_pose(i);
    ASSERT_EQ(got.sequence, want->sequence);
    EXPECT_EQ(got.times.capture_ns, want->times.capture_ns);
    EXPECT_EQ(got.times.inferred_ns, want->times.inferred_ns);
    EXPECT_EQ(got.times.published_ns, want->times.published_ns);
    EXPECT_EQ(got.joints_m, want->joints_m);
    EXPECT_EQ(got.limb_directions, want->limb_directions);
    EXPECT_EQ(got.valid, want->valid);
    EXPECT_EQ(got.confidence, want->confidence);
  }
  PipelineStatus status;
  status.state = "no_signal";
  server.publish_status(status);
  ASSERT_FALSE(client.read(text));
  const ServerMessage got_status = decode_json_or_fail(text);
  ASSERT_TRUE(std::holds_alternative<PipelineStatus>(got_status));
  EXPECT_EQ(std::get<PipelineStatus>(got_status).state, "no_signal");
}

TEST(WebSocketServer, SubscribeToBinarySwitchesToBinaryFrames) {
  PoseServer server(test_config(), test_hello());
  server.start();
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));  // JSON hello
  ASSERT_FALSE(client.write_text("{\"type\":\"subscribe\",\"format\":\"binary\"}"));
  ASSERT_FALSE(client.read(text));
  EXPECT_TRUE(client.got_binary());
  const auto hello = decode_server_binary(text);
  ASSERT_TRUE(hello.ok()) << hello.error();
  EXPECT_TRUE(std::holds_alternative<HelloMessage>(hello.value()));
  server.publish(make_pose(5));
  ASSERT_FALSE(client.read(text));
  EXPECT_TRUE(client.got_binary());
  const auto pose = decode_server_binary(text);
  ASSERT_TRUE(pose.ok()) << pose.error();
  EXPECT_EQ(std::get<PoseFrame>(pose.value()).joints_m, make_pose(5)->joints_m);
}

TEST(WebSocketServer, GarbageDropsThatClientWithAReasonAndAPolicyClose) {
  PoseServer server(test_config(), test_hello());
  server.start();
  auto other = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  ASSERT_TRUE(server.wait_for_clients(2, kTimeout));
  ASSERT_FALSE(client.write_text("hello, is this thing on?"));
  ASSERT_FALSE(client.read(text));
  const ServerMessage error = decode_json_or_fail(text);
  ASSERT_TRUE(std::holds_alternative<ErrorMessage>(error)) << text;
  EXPECT_EQ(std::get<ErrorMessage>(error).code, ErrorCode::kBadMessage);
  EXPECT_EQ(client.read(text), websocket::error::closed);
  EXPECT_EQ(client.reason().code, websocket::close_code::policy_error);
  EXPECT_EQ(server.stats().bad_clients, 1u);

  server.publish(make_pose(3));
  const auto pose = other->read_pose(kTimeout);
  ASSERT_TRUE(pose.ok()) << pose.error();
  EXPECT_EQ(pose.value().sequence, 3u);
}

TEST(WebSocketServer, ANonWebSocketConnectionIsDroppedAtTheHandshake) {
  PoseServer server(test_config(), test_hello());
  server.start();
  asio::io_context io;
  tcp::socket raw(io);
  raw.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server.websocket_port()));
  asio::write(raw, asio::buffer(std::string("\x16\x03\x01 not http at all\r\n\r\n")));
  // Read until the server hangs up (whatever it answers first); a deadline guards the test.
  const timeval limit{5, 0};
  ASSERT_EQ(setsockopt(raw.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit), 0);
  beast::error_code ec;
  char buffer[1024];
  while (!ec)
    raw.read_some(asio::buffer(buffer), ec);
  EXPECT_TRUE(ec == asio::error::eof || ec == asio::error::connection_reset) << ec.message();
  EXPECT_EQ(server.stats().bad_clients, 1u);
  EXPECT_EQ(server.client_count(), 0u);
}

TEST(WebSocketServer, ClientOverTheLimitIsToldAndClosedWithTryAgainLater) {
  PublishConfig config = test_config();
  config.max_clients = 1;
  PoseServer server(config, test_hello());
  server.start();
  auto first = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  const ServerMessage error = decode_json_or_fail(text);
  ASSERT_TRUE(std::holds_alternative<ErrorMessage>(error)) << text;
  EXPECT_EQ(std::get<ErrorMessage>(error).code, ErrorCode::kClientLimit);
  EXPECT_EQ(client.read(text), websocket::error::closed);
  EXPECT_EQ(client.reason().code, websocket::close_code::try_again_later);
}

TEST(WebSocketServer, StopClosesWithGoingAway) {
  PoseServer server(test_config(), test_hello());
  server.start();
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  ASSERT_TRUE(server.wait_for_clients(1, kTimeout));
  // stop() waits for the close handshake, which needs this client to read: stop elsewhere.
  auto stopped = std::async(std::launch::async, [&] { server.stop(); });
  ASSERT_FALSE(client.read(text));
  const ServerMessage bye = decode_json_or_fail(text);
  ASSERT_TRUE(std::holds_alternative<ErrorMessage>(bye)) << text;
  EXPECT_EQ(std::get<ErrorMessage>(bye).code, ErrorCode::kShuttingDown);
  EXPECT_EQ(client.read(text), websocket::error::closed);
  EXPECT_EQ(client.reason().code, websocket::close_code::going_away);
  EXPECT_EQ(stopped.wait_for(kTimeout), std::future_status::ready);
}

}  // namespace
}  // namespace ego3dpose::publish
