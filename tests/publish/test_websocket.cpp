// The WebSocket server, read with Beast's client side over loopback, and the viewer's HTTP
// files and preview frames on the same port.

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <optional>
#include <string>
#include <thread>

#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <ego3dpose/publish/pose_server.hpp>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/publish/client.hpp>

#include "support/publish_fixtures.hpp"
#include "support/ws_client.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace http = beast::http;
using tcp = asio::ip::tcp;

constexpr auto kTimeout = 5s;

PublishConfig test_config() {
  PublishConfig config = test::any_port_config();
  config.queue_depth = 256;
  return config;
}

using test::test_hello;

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

// Reads an `error` message and then the close, in the order protocol.md promises; returns the
// error's text.
std::string expect_error_then_close(WsClient& client, ErrorCode code, websocket::close_code close) {
  std::string text;
  EXPECT_FALSE(client.read(text));
  const ServerMessage message = decode_json_or_fail(text);
  if (!std::holds_alternative<ErrorMessage>(message)) {
    ADD_FAILURE() << "not an error message: " << text;
    return "";
  }
  const ErrorMessage& error = std::get<ErrorMessage>(message);
  EXPECT_EQ(error.code, code) << text;
  EXPECT_EQ(client.read(text), websocket::error::closed);
  EXPECT_EQ(client.reason().code, close);
  return error.message;
}

// A well-behaved client still gets the next pose after another client was thrown out.
void expect_next_pose_reaches(PoseServer& server, PoseClient& other, uint64_t sequence) {
  server.publish(make_pose(sequence));
  const auto pose = other.read_pose(kTimeout);
  ASSERT_TRUE(pose.ok()) << pose.error();
  EXPECT_EQ(pose.value().sequence, sequence);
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
  expect_error_then_close(client, ErrorCode::kBadMessage, websocket::close_code::policy_error);
  EXPECT_EQ(server.stats().bad_clients, 1u);
  expect_next_pose_reaches(server, *other, 3);
}

TEST(WebSocketServer, AnOversizedMessageGetsTheErrorThenClose1009) {
  PoseServer server(test_config(), test_hello());
  server.start();
  auto other = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  ASSERT_TRUE(server.wait_for_clients(2, kTimeout));
  // 64 KiB: far over the 1024-byte limit, so the server answers before it has read it all.
  ASSERT_FALSE(
      client.write_text("{\"type\":\"ping\",\"token\":\"" + std::string(65536, 'x') + "\"}"));
  const std::string why =
      expect_error_then_close(client, ErrorCode::kBadMessage, websocket::close_code::too_big);
  EXPECT_NE(why.find("longer than 1024 bytes"), std::string::npos) << why;
  EXPECT_EQ(server.stats().bad_clients, 1u);

  // A message of exactly the limit is still a message (a ping padded with spaces).
  WsClient second(server.websocket_port());
  ASSERT_FALSE(second.read(text));
  const std::string ping = "{\"type\":\"ping\",\"token\":7";
  ASSERT_FALSE(second.write_text(ping + std::string(1024 - ping.size() - 1, ' ') + "}"));
  ASSERT_FALSE(second.read(text));
  EXPECT_TRUE(std::holds_alternative<PongMessage>(decode_json_or_fail(text))) << text;

  expect_next_pose_reaches(server, *other, 4);
}

TEST(WebSocketServer, TextThatIsNotUtf8FailsTheConnectionWith1007) {
  PoseServer server(test_config(), test_hello());
  server.start();
  WsClient client(server.websocket_port());
  std::string text;
  ASSERT_FALSE(client.read(text));
  ASSERT_FALSE(client.write_text("{\"type\":\"ping\",\"token\":\"\xff\xfe\"}"));
  EXPECT_EQ(client.read(text), websocket::error::closed);
  EXPECT_EQ(client.reason().code, websocket::close_code::bad_payload);
  // Beast sends the close frame before the server's read completes with the error.
  const auto deadline = std::chrono::steady_clock::now() + kTimeout;
  while (server.stats().bad_clients == 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(1ms);
  EXPECT_EQ(server.stats().bad_clients, 1u);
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

// Sends `request` as it is on a new connection; the first line of the answer ("" if none).
std::string first_reply_line(uint16_t port, const std::string& request) {
  asio::io_context io;
  tcp::socket raw(io);
  raw.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  const timeval limit{5, 0};
  setsockopt(raw.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  beast::error_code ec;
  asio::write(raw, asio::buffer(request), ec);
  std::string reply;
  char buffer[1024];
  while (!ec && reply.find("\r\n") == std::string::npos) {
    const size_t n = raw.read_some(asio::buffer(buffer), ec);
    reply.append(buffer, n);
  }
  return reply.substr(0, reply.find("\r\n"));
}

TEST(WebSocketServer, BadRequestsGetTheHttpStatusThatSaysWhyInsteadOfADroppedConnection) {
  PoseServer server(test_config(), test_hello());
  server.start();
  const uint16_t port = server.websocket_port();
  const std::string upgrade =
      "Host: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Version: 13\r\n";
  EXPECT_EQ(first_reply_line(port, "GET / HTTP/1.1\r\n" + upgrade +
                                       "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"),
            "HTTP/1.1 101 Switching Protocols");
  for (const char* key : {"short", "dGhlIHNhbXBsZSBub25jZQ=", "dGhlIHNhbXBsZSBub25jZR==",
                          "dGhlIHNhbXBsZS!ub25jZQ=="}) {
    EXPECT_EQ(first_reply_line(
                  port, "GET / HTTP/1.1\r\n" + upgrade + "Sec-WebSocket-Key: " + key + "\r\n\r\n"),
              "HTTP/1.1 400 Bad Request")
        << "key " << key;
  }
  EXPECT_EQ(first_reply_line(port, "GET /admin HTTP/1.1\r\n" + upgrade +
                                       "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"),
            "HTTP/1.1 404 Not Found");
  EXPECT_EQ(first_reply_line(port,
                             "POST / HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                             "Content-Length: 11\r\n\r\nhello world"),
            "HTTP/1.1 405 Method Not Allowed");
  EXPECT_EQ(first_reply_line(port, "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " +
                                       std::string(20000, 'a') + "\r\n\r\n"),
            "HTTP/1.1 431 Request Header Fields Too Large");
  EXPECT_EQ(first_reply_line(port, "\x16\x03\x01 not http at all\r\n\r\n"),
            "HTTP/1.1 400 Bad Request");
}

TEST(WebSocketServer, ClientOverTheLimitIsToldAndClosedWithTryAgainLater) {
  PublishConfig config = test_config();
  config.max_clients = 1;
  PoseServer server(config, test_hello());
  server.start();
  auto first = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  WsClient client(server.websocket_port());
  expect_error_then_close(client, ErrorCode::kClientLimit, websocket::close_code::try_again_later);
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
  expect_error_then_close(client, ErrorCode::kShuttingDown, websocket::close_code::going_away);
  EXPECT_EQ(stopped.wait_for(kTimeout), std::future_status::ready);
}

}  // namespace
}  // namespace ego3dpose::publish

namespace ego3dpose::publish {
namespace {

// One HTTP request on its own connection, as a browser fetches the viewer's files.
http::response<http::string_body> http_request(uint16_t port, http::verb method,
                                               const std::string& target) {
  asio::io_context io;
  beast::tcp_stream stream(io);
  stream.expires_after(kTimeout);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::empty_body> request(method, target, 11);
  request.set(http::field::host, "127.0.0.1");
  http::write(stream, request);
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.skip(method == http::verb::head);  // a HEAD reply has a length but no body
  http::read(stream, buffer, parser);
  return parser.release();
}

// A WebSocket upgrade as a browser sends it, with its Host and (when not empty) Origin; the
// HTTP status of the answer (101: accepted).
unsigned upgrade_status(uint16_t port, const std::string& host, const std::string& origin) {
  asio::io_context io;
  beast::tcp_stream stream(io);
  stream.expires_after(kTimeout);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::empty_body> request(http::verb::get, "/", 11);
  request.set(http::field::host, host);
  request.set(http::field::upgrade, "websocket");
  request.set(http::field::connection, "Upgrade");
  request.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
  request.set(http::field::sec_websocket_version, "13");
  if (!origin.empty()) request.set(http::field::origin, origin);
  http::write(stream, request);
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  http::read_header(stream, buffer, parser);
  return parser.get().result_int();
}

TEST(WebSocketServer, OnlyTheViewersOwnPageAndListedOriginsMayOpenTheStream) {
  // A web page in the user's own browser could otherwise read their body's poses (and camera
  // images) from ws://127.0.0.1:7452/.
  PublishConfig config = test_config();
  config.allowed_origins = {"https://studio.example.org"};
  PoseServer server(config, test_hello());
  server.start();
  const uint16_t port = server.websocket_port();
  const std::string self = "127.0.0.1:" + std::to_string(port);
  EXPECT_EQ(upgrade_status(port, self, ""), 101u) << "non-browser clients send no Origin";
  EXPECT_EQ(upgrade_status(port, self, "http://" + self), 101u) << "the viewer page itself";
  const std::string local = "localhost:" + std::to_string(port);
  EXPECT_EQ(upgrade_status(port, local, "http://" + local), 101u);
  EXPECT_EQ(upgrade_status(port, self, "https://studio.example.org"), 101u) << "listed";
  EXPECT_EQ(upgrade_status(port, self, "http://evil.example"), 403u);
  EXPECT_EQ(upgrade_status(port, self, "null"), 403u) << "a sandboxed or file:// page";
  // DNS rebinding: evil.example resolved to 127.0.0.1, so Host and Origin agree.
  const std::string rebound = "evil.example:" + std::to_string(port);
  EXPECT_EQ(upgrade_status(port, rebound, "http://" + rebound), 403u);

  config.allowed_origins = {"*"};
  PoseServer open_server(config, test_hello());
  open_server.start();
  EXPECT_EQ(upgrade_status(open_server.websocket_port(), self, "http://evil.example"), 101u);
}

class ViewerFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("ego3dpose-viewer-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_ / "viewer");
    std::ofstream(dir_ / "viewer" / "index.html") << "<!doctype html><title>v</title>";
    std::ofstream(dir_ / "viewer" / "viewer.js") << "console.log(1);";
    std::ofstream(dir_ / "secret.txt") << "not for the web";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(ViewerFiles, HttpGetOnTheWebSocketPortServesTheBundleAndNothingOutsideIt) {
  PublishConfig config = test_config();
  config.viewer_root = (dir_ / "viewer").string();
  PoseServer server(config, test_hello());
  server.start();
  const uint16_t port = server.websocket_port();

  const auto index = http_request(port, http::verb::get, "/");
  EXPECT_EQ(index.result(), http::status::ok);
  EXPECT_EQ(index.body(), "<!doctype html><title>v</title>");
  EXPECT_EQ(index[http::field::content_type], "text/html; charset=utf-8");
  const auto script = http_request(port, http::verb::get, "/viewer.js?v=2");
  EXPECT_EQ(script.result(), http::status::ok);
  EXPECT_EQ(script.body(), "console.log(1);");
  EXPECT_EQ(script[http::field::content_type], "text/javascript; charset=utf-8");
  const auto head = http_request(port, http::verb::head, "/viewer.js");
  EXPECT_EQ(head.result(), http::status::ok);
  EXPECT_EQ(head[http::field::content_length], "15");

  for (const char* outside : {"/../secret.txt", "/%2e%2e/secret.txt", "//secret.txt", "/.hidden",
                              "/missing.js", "/sub/viewer.js", "secret.txt"}) {
    const auto reply = http_request(port, http::verb::get, outside);
    EXPECT_EQ(reply.result(), http::status::not_found) << outside;
    EXPECT_EQ(reply.body().find("not for the web"), std::string::npos) << outside;
  }
  const auto post = http_request(port, http::verb::post, "/");
  EXPECT_EQ(post.result(), http::status::method_not_allowed);
  EXPECT_EQ(post[http::field::allow], "GET, HEAD");

  // Page loads are neither clients nor bad clients, and the WebSocket still works after them.
  EXPECT_EQ(server.stats().bad_clients, 0u);
  WsClient client(port);
  std::string text;
  ASSERT_FALSE(client.read(text));
  EXPECT_TRUE(std::holds_alternative<HelloMessage>(decode_json_or_fail(text)));
}

TEST_F(ViewerFiles, WithoutTheBundleThePageSaysWhereItLooked) {
  PublishConfig config = test_config();
  config.viewer_root = (dir_ / "nowhere").string();
  PoseServer server(config, test_hello());
  server.start();
  const auto reply = http_request(server.websocket_port(), http::verb::get, "/");
  EXPECT_EQ(reply.result(), http::status::not_found);
  EXPECT_NE(reply.body().find((dir_ / "nowhere" / "index.html").string()), std::string::npos)
      << reply.body();
  EXPECT_NE(reply.body().find("publish.viewer_root"), std::string::npos) << reply.body();
}

std::string base64_decode(const std::string& text) {
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  uint32_t bits = 0;
  int count = 0;
  for (const char c : text) {
    if (c == '=') break;
    bits = bits << 6 | static_cast<uint32_t>(alphabet.find(c));
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<char>((bits >> count) & 0xff));
    }
  }
  return out;
}

// A subscribe is handled on the server's io thread: wait (at most kTimeout) for its effect.
uint32_t wait_for_frame_viewers(const PoseServer& server, uint32_t count) {
  const auto deadline = std::chrono::steady_clock::now() + kTimeout;
  while (server.frame_viewers() != count && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(1ms);
  return server.frame_viewers();
}

TEST(PreviewFrames, Base64MatchesTheStandardAlphabetAndPadding) {
  EXPECT_EQ(base64_encode(""), "");
  EXPECT_EQ(base64_encode("f"), "Zg==");
  EXPECT_EQ(base64_encode("fo"), "Zm8=");
  EXPECT_EQ(base64_encode("foo"), "Zm9v");
  EXPECT_EQ(base64_encode("foobar"), "Zm9vYmFy");
  EXPECT_EQ(base64_encode(std::string("\xff\x00\xfe", 3)), "/wD+");
}

TEST(PreviewFrames, GoOnlyToWebSocketViewersThatAskAtTheConfiguredRate) {
  PublishConfig config = test_config();
  config.preview_rate_hz = 10.0f;
  PoseServer server(config, test_hello());
  server.start();
  WsClient viewer(server.websocket_port());
  WsClient plain(server.websocket_port());
  std::string text;
  ASSERT_FALSE(viewer.read(text));  // hello
  ASSERT_FALSE(plain.read(text));
  EXPECT_FALSE(server.wants_preview(1'000'000'000)) << "nobody asked for frames yet";

  ASSERT_FALSE(viewer.write_text(R"({"type":"subscribe","frames":true})"));
  ASSERT_EQ(wait_for_frame_viewers(server, 1), 1u);
  // 10 Hz: a frame 50 ms after the last one is not due, one 100 ms after is (5% slack).
  EXPECT_TRUE(server.wants_preview(2'000'000'000));
  EXPECT_FALSE(server.wants_preview(2'050'000'000));
  EXPECT_TRUE(server.wants_preview(2'096'000'000));
  EXPECT_TRUE(server.wants_preview(1'000'000'000)) << "a replay that loops starts again";

  auto frame = std::make_shared<PreviewFrame>();
  frame->sequence = 42;
  frame->capture_ns = 2'096'000'000;
  frame->width = frame->height = 256;
  frame->left_jpeg = std::string("\xff\xd8left\x00\xff\xd9", 8);
  frame->right_jpeg = "right image";
  frame->joints_2d_px[2] = 12.5f;  // left eye, joint 1
  frame->joints_2d_px[3] = 200.0f;
  frame->joints_2d_px[(16 + 15) * 2] = 255.0f;  // right eye, joint 15
  frame->joints_2d_px[(16 + 15) * 2 + 1] = 0.0f;
  server.publish_preview(frame);
  ASSERT_FALSE(viewer.read(text));
  const nlohmann::json got = nlohmann::json::parse(text);
  ASSERT_EQ(got.at("type"), "frame") << text.substr(0, 200);
  EXPECT_EQ(got.at("seq"), 42);
  EXPECT_EQ(got.at("t_capture_ns"), 2'096'000'000);
  EXPECT_EQ(got.at("width"), 256);
  EXPECT_EQ(base64_decode(got.at("left_jpeg")), frame->left_jpeg);
  EXPECT_EQ(base64_decode(got.at("right_jpeg")), frame->right_jpeg);
  const auto& joints = got.at("joints_2d");
  ASSERT_EQ(joints.size(), 2u);
  ASSERT_EQ(joints[0].size(), 16u);
  EXPECT_TRUE(joints[0][0].is_null()) << "NaN (no 2D estimate) is null";
  EXPECT_EQ(joints[0][1], nlohmann::json::parse("[12.5,200]"));
  EXPECT_EQ(joints[1][15], nlohmann::json::parse("[255,0]"));
  server.publish(make_pose(7));
  ASSERT_FALSE(viewer.read(text));
  EXPECT_TRUE(std::holds_alternative<PoseFrame>(decode_json_or_fail(text)));
  // The client that did not ask gets the pose and no frame.
  ASSERT_FALSE(plain.read(text));
  EXPECT_TRUE(std::holds_alternative<PoseFrame>(decode_json_or_fail(text))) << text.substr(0, 80);

  ASSERT_FALSE(viewer.write_text(R"({"type":"subscribe","frames":false})"));
  EXPECT_EQ(wait_for_frame_viewers(server, 0), 0u);
  EXPECT_FALSE(server.wants_preview(5'000'000'000));
}

TEST(PreviewFrames, AViewerThatLeavesNoLongerCounts) {
  PoseServer server(test_config(), test_hello());
  server.start();
  {
    WsClient viewer(server.websocket_port());
    std::string text;
    ASSERT_FALSE(viewer.read(text));
    ASSERT_FALSE(viewer.write_text(R"({"type":"subscribe","frames":true})"));
    ASSERT_EQ(wait_for_frame_viewers(server, 1), 1u);
  }
  ASSERT_TRUE(server.wait_for_clients_at_most(0, kTimeout));
  EXPECT_EQ(server.frame_viewers(), 0u);
}

}  // namespace
}  // namespace ego3dpose::publish
