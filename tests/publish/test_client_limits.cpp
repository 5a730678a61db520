// No client can lock the others out (issue 38): a socket that never reads is cut off once it
// takes nothing for write_timeout_ms, or sooner when its slot is wanted; one remote host gets
// max_clients_per_address; each port keeps reserved_clients_per_port; requests that never finish
// hold no client slot, are bounded in number and time, and the oldest make room for new ones;
// a flood writes a few log lines and counts the rest; repeated Origin/Host headers and repeated
// JSON keys are refused. Every attack runs over real loopback sockets; other 127.x.y.z source
// addresses stand in for other hosts.
#include <algorithm>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <sys/socket.h>
#include <sys/time.h>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/publish/pose_server.hpp>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>

#include <ego3dpose/publish/client.hpp>

#include "support/log_capture.hpp"
#include "support/publish_fixtures.hpp"
#include "support/ws_client.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

constexpr auto kTimeout = 5s;

PublishConfig test_config() {
  return test::any_port_config();
}

using test::test_hello;

std::shared_ptr<const PoseFrame> make_pose(uint64_t seq) {
  auto p = std::make_shared<PoseFrame>();
  p->sequence = seq;
  p->times.capture_ns = 5'000'000'000 + static_cast<int64_t>(seq) * 33'333'333;
  p->valid = true;
  return p;
}

// A connection from `source` (every 127.x.y.z is this machine; other than 127.0.0.1 it stands
// in for another host). `receive_buffer`: small, for a client that is not going to read.
class RawClient {
 public:
  RawClient(const char* source, uint16_t port, int receive_buffer = 0) {
    socket_.open(tcp::v4());
    if (receive_buffer > 0)
      socket_.set_option(asio::socket_base::receive_buffer_size(receive_buffer));
    socket_.bind(tcp::endpoint(asio::ip::make_address(source), 0));
    socket_.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    const timeval limit{5, 0};
    setsockopt(socket_.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  }

  void send(const std::string& bytes) { asio::write(socket_, asio::buffer(bytes)); }

  // The next server message, or nullopt once the connection ends (or 5 s pass).
  std::optional<ServerMessage> next() {
    for (;;) {
      const Scan<ServerMessage> scan = scan_server_stream(pending_.data(), pending_.size());
      if (scan.status == ScanStatus::kMessage) {
        pending_.erase(pending_.begin(), pending_.begin() + static_cast<long>(scan.consumed));
        return scan.message;
      }
      if (scan.status == ScanStatus::kSkip || scan.status == ScanStatus::kIgnored) {
        pending_.erase(pending_.begin(), pending_.begin() + static_cast<long>(scan.consumed));
        continue;
      }
      if (scan.status == ScanStatus::kError) return std::nullopt;
      uint8_t buffer[4096];
      boost::system::error_code ec;
      const size_t n = socket_.read_some(asio::buffer(buffer), ec);
      if (ec) return std::nullopt;
      pending_.insert(pending_.end(), buffer, buffer + n);
    }
  }

  // Served (a hello first), or refused (the error's text).
  std::string first_message_kind() {
    const std::optional<ServerMessage> first = next();
    if (!first) return "closed";
    if (std::holds_alternative<HelloMessage>(*first)) return "hello";
    if (const auto* error = std::get_if<ErrorMessage>(&*first)) return error->message;
    return "other";
  }

  // Raw bytes (HTTP answers); false once the connection ends.
  bool read_some(std::string& out) {
    char buffer[4096];
    boost::system::error_code ec;
    const size_t n = socket_.read_some(asio::buffer(buffer), ec);
    out.assign(buffer, n);
    return !ec;
  }

  // Reads until the connection ends; false if it is still open after `limit`.
  bool ends_within(std::chrono::seconds limit) {
    const auto deadline = Clock::now() + limit;
    uint8_t buffer[65536];
    while (Clock::now() < deadline) {
      boost::system::error_code ec;
      socket_.read_some(asio::buffer(buffer), ec);
      if (ec && ec != asio::error::would_block && ec != asio::error::try_again) return true;
    }
    return false;
  }

 private:
  asio::io_context io_;
  tcp::socket socket_{io_};
  std::vector<uint8_t> pending_;
};

// Publishes a pose every `period` until `done()` or `limit`; true if done() came true.
template <typename Done>
bool publish_until(PoseServer& server, Done done, std::chrono::milliseconds period,
                   std::chrono::seconds limit) {
  const auto deadline = Clock::now() + limit;
  for (uint64_t seq = 0; Clock::now() < deadline; ++seq) {
    if (done()) return true;
    server.publish(make_pose(seq));
    std::this_thread::sleep_for(period);
  }
  return done();
}

TEST(ClientLimits, AClientThatNeverReadsIsCutOffOnceItsSocketTakesNothingForTheWriteTimeout) {
  PublishConfig config = test_config();
  config.write_timeout_ms = 300;
  // Before the server's io thread starts logging, and destroyed after it ends.
  test::LogCapture log("publish");
  PoseServer server(config, test_hello());
  server.start();
  RawClient squatter("127.0.0.1", server.json_port(), 4096);  // connects and never reads
  ASSERT_TRUE(server.wait_for_clients(1, kTimeout));

  ASSERT_TRUE(publish_until(
      server, [&] { return server.stats().stalled == 1; }, 5ms, 20s))
      << "the squatter still holds its slot";
  ASSERT_TRUE(server.wait_for_clients_at_most(0, kTimeout));
  EXPECT_TRUE(squatter.ends_within(5s)) << "its connection is closed (reset), not left open";
  EXPECT_EQ(server.stats().evicted, 0u);
  EXPECT_EQ(log.count("took no bytes"), 1) << "logged once";

  // Status carries the counter to every client.
  auto reader = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  PipelineStatus status;
  status.state = "running";
  server.publish_status(status);
  for (;;) {
    const auto message = reader->read(kTimeout);
    ASSERT_TRUE(message.ok()) << message.error();
    if (const auto* got = std::get_if<PipelineStatus>(&message.value())) {
      EXPECT_EQ(got->connections.at("stalled"), 1u);
      EXPECT_EQ(got->connections.at("accepted"), 2u);
      break;
    }
  }
}

TEST(ClientLimits, ANewClientTakesTheSlotOfOneThatHasStoppedReading) {
  PublishConfig config = test_config();
  config.max_clients = 2;
  config.reserved_clients_per_port = 0;
  config.write_timeout_ms = 0;  // only a newcomer's need ends a stalled client here
  PoseServer server(config, test_hello());
  server.start();
  RawClient first("127.0.0.1", server.json_port(), 4096);
  RawClient second("127.0.0.1", server.json_port(), 4096);
  ASSERT_TRUE(server.wait_for_clients(2, kTimeout));
  for (uint64_t seq = 0; seq < 400; ++seq) {  // far more than two small socket buffers hold
    server.publish(make_pose(seq));
    std::this_thread::sleep_for(1ms);
  }
  std::this_thread::sleep_for(800ms);  // both writes now wait longer than 500 ms

  RawClient newcomer("127.0.0.1", server.json_port());
  EXPECT_EQ(newcomer.first_message_kind(), "hello");
  RawClient another("127.0.0.1", server.tcp_port());
  EXPECT_EQ(another.first_message_kind(), "hello");
  EXPECT_EQ(server.stats().evicted, 2u);
  // The newcomers have nothing waiting to be written: they are not stalled, and keep their slots.
  RawClient refused("127.0.0.1", server.json_port());
  EXPECT_EQ(refused.first_message_kind(), "client limit of 2 reached; try again later");
  EXPECT_EQ(server.client_count(), 2u);
}

TEST(ClientLimits, OneRemoteHostGetsAtMostItsShareOfTheSlotsThisMachineIsNotLimited) {
  PublishConfig config = test_config();
  config.max_clients = 6;
  config.max_clients_per_address = 2;
  config.reserved_clients_per_port = 0;
  PoseServer server(config, test_hello());
  server.start();
  // Each client reads its answer before the next connects: the ports accept independently, so
  // connections made back to back may be admitted in any order.
  RawClient a1("127.0.0.2", server.json_port());
  EXPECT_EQ(a1.first_message_kind(), "hello");
  RawClient a2("127.0.0.2", server.tcp_port());
  EXPECT_EQ(a2.first_message_kind(), "hello");
  RawClient a3("127.0.0.2", server.json_port());
  EXPECT_EQ(a3.first_message_kind(),
            "client limit of 2 per address reached for 127.0.0.2; try again later");
  RawClient b1("127.0.0.3", server.json_port());
  EXPECT_EQ(b1.first_message_kind(), "hello");
  std::vector<std::unique_ptr<RawClient>> local;
  for (int i = 0; i < 3; ++i) {
    local.push_back(std::make_unique<RawClient>("127.0.0.1", server.json_port()));
    EXPECT_EQ(local.back()->first_message_kind(), "hello") << "local client " << i;
  }
  const ServerStats stats = server.stats();
  EXPECT_EQ(stats.clients, 6u);
  EXPECT_EQ(stats.refused, 1u);
  EXPECT_EQ(stats.refused_address, 1u);
}

TEST(ClientLimits, EveryEnabledPortKeepsItsReservedSlots) {
  PublishConfig config = test_config();
  config.max_clients = 6;
  config.reserved_clients_per_port = 2;
  PoseServer server(config, test_hello());
  server.start();
  std::vector<std::unique_ptr<RawClient>> json;
  for (int i = 0; i < 3; ++i)
    json.push_back(std::make_unique<RawClient>("127.0.0.1", server.json_port()));
  EXPECT_EQ(json[0]->first_message_kind(), "hello");
  EXPECT_EQ(json[1]->first_message_kind(), "hello");
  EXPECT_EQ(json[2]->first_message_kind(),
            "client limit of 2 reached for json-lines clients (the other ports keep 4 slots); try "
            "again later");
  RawClient tcp1("127.0.0.1", server.tcp_port()), tcp2("127.0.0.1", server.tcp_port());
  EXPECT_EQ(tcp1.first_message_kind(), "hello");
  EXPECT_EQ(tcp2.first_message_kind(), "hello");
  test::WsClient ws1(server.websocket_port()), ws2(server.websocket_port());
  std::string text;
  ASSERT_FALSE(ws1.read(text));
  EXPECT_NE(text.find("\"hello\""), std::string::npos) << text;
  ASSERT_FALSE(ws2.read(text));
  EXPECT_NE(text.find("\"hello\""), std::string::npos) << text;
  EXPECT_EQ(server.stats().refused_port, 1u);
  EXPECT_EQ(server.client_count(), 6u);
}

// Sends `request` on a new connection from 127.0.0.1; the first line of the answer ("" if none).
std::string first_reply_line(uint16_t port, const std::string& request) {
  RawClient client("127.0.0.1", port);
  client.send(request);
  std::string reply;
  for (;;) {
    const auto line_end = reply.find("\r\n");
    if (line_end != std::string::npos) return reply.substr(0, line_end);
    std::string more;
    if (!client.read_some(more)) return reply;
    reply += more;
  }
}

constexpr const char* kUpgrade =
    "GET / HTTP/1.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";

TEST(ClientLimits, ARepeatedOriginOrHostHeaderIsRefused) {
  PoseServer server(test_config(), test_hello());
  server.start();
  const uint16_t port = server.websocket_port();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(port) + "\r\n";
  const std::string own_origin = "Origin: http://127.0.0.1:" + std::to_string(port) + "\r\n";
  EXPECT_EQ(first_reply_line(port, kUpgrade + host + own_origin + "\r\n"),
            "HTTP/1.1 101 Switching Protocols");
  // Issue 38: the first Origin was the viewer's own, the second a hostile page's.
  EXPECT_EQ(
      first_reply_line(port, kUpgrade + host + own_origin + "Origin: http://evil.example\r\n\r\n"),
      "HTTP/1.1 400 Bad Request");
  EXPECT_EQ(first_reply_line(port, kUpgrade + host + "Host: evil.example\r\n\r\n"),
            "HTTP/1.1 400 Bad Request");
  EXPECT_EQ(first_reply_line(port, "GET / HTTP/1.1\r\n" + host + host + "\r\n"),
            "HTTP/1.1 400 Bad Request");
  EXPECT_EQ(server.client_count(), 0u);
}

TEST(ClientLimits, AJsonMessageWithARepeatedKeyIsABadMessage) {
  PoseServer server(test_config(), test_hello());
  server.start();
  RawClient client("127.0.0.1", server.json_port());
  ASSERT_EQ(client.first_message_kind(), "hello");
  client.send("{\"type\":\"ping\",\"type\":\"subscribe\"}\n");
  std::optional<ServerMessage> answer;
  do {
    answer = client.next();
  } while (answer && !std::holds_alternative<ErrorMessage>(*answer));
  ASSERT_TRUE(answer) << "no error message before the close";
  EXPECT_EQ(std::get<ErrorMessage>(*answer).code, ErrorCode::kBadMessage);
  EXPECT_EQ(std::get<ErrorMessage>(*answer).message,
            "the key \"type\" appears twice in one object");
}

TEST(ClientLimits, RequestsThatNeverFinishHoldNoSlotAndTheOldestMakeRoomForNewOnes) {
  PublishConfig config = test_config();
  config.max_clients = 3;
  config.max_pending_requests = 8;
  config.max_pending_requests_per_address = 4;
  config.handshake_timeout_ms = 60000;  // only newer requests end these
  PoseServer server(config, test_hello());
  server.start();
  const uint16_t port = server.websocket_port();
  // A slowloris from another host and from this one: headers that never end.
  std::vector<std::unique_ptr<RawClient>> drips;
  for (const char* source : {"127.0.0.2", "127.0.0.1"}) {
    for (int i = 0; i < 20; ++i) {
      drips.push_back(std::make_unique<RawClient>(source, port));
      drips.back()->send("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Drip: ");
    }
  }
  // Page loads and stream clients from this machine still get through, and no client slot was
  // taken by the drips.
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(
        first_reply_line(port, "GET /index.html HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").substr(0, 9),
        "HTTP/1.1 ")
        << "page load " << i;
  }
  for (int i = 0; i < 3; ++i) {
    test::WsClient client(port);
    std::string text;
    ASSERT_FALSE(client.read(text));
    EXPECT_NE(text.find("\"hello\""), std::string::npos) << text;
  }
  const ServerStats stats = server.stats();
  EXPECT_LE(stats.pending_requests, 8u);
  EXPECT_GE(stats.requests_cut, 32u) << "40 drips, at most 8 pending at once";
  EXPECT_EQ(stats.refused, 0u);
}

TEST(ClientLimits, ARequestNotCompleteWithinTheHandshakeTimeoutIsClosed) {
  PublishConfig config = test_config();
  config.handshake_timeout_ms = 300;
  PoseServer server(config, test_hello());
  server.start();
  RawClient drip("127.0.0.1", server.websocket_port());
  drip.send("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n");
  EXPECT_TRUE(drip.ends_within(4s));
  EXPECT_EQ(server.stats().handshake_timeouts, 1u);
}

TEST(ClientLimits, AFloodOfBadClientsWritesAFewLinesAndCountsTheRest) {
  PublishConfig config = test_config();
  config.max_clients = 100;
  // Before the server's io thread starts logging, and destroyed after it ends.
  test::LogCapture log("publish");
  PoseServer server(config, test_hello());
  server.start();
  constexpr int kBad = 40;
  for (int i = 0; i < kBad; ++i) {
    RawClient bad("127.0.0.1", server.tcp_port());
    bad.send("GET / HTTP/1.1\r\n\r\n");  // not our protocol
    EXPECT_TRUE(bad.ends_within(5s));
  }
  const ServerStats stats = server.stats();
  EXPECT_EQ(stats.bad_clients, static_cast<uint64_t>(kBad));
  // 5 lines of a kind per 10 s; a slow run (a sanitizer) may span two intervals.
  EXPECT_LE(log.count("sent a bad message"), 10);
  EXPECT_GE(log.count("sent a bad message"), 1);
  EXPECT_LE(log.count("connected (tcp)"), 10);
  // Every line held back is counted: the connect and bad-message lines of each client.
  EXPECT_GE(stats.log_lines_suppressed, 2u * (kBad - 10));
}

}  // namespace
}  // namespace ego3dpose::publish
