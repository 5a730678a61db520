// PoseServer over real loopback sockets (ephemeral ports), read with PoseClient.

#include <chrono>
#include <istream>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include <sys/socket.h>
#include <sys/time.h>

#include <ego3dpose/publish/pose_server.hpp>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>

#include <ego3dpose/publish/client.hpp>

#include "support/publish_fixtures.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

constexpr auto kTimeout = 5s;

PublishConfig test_config() {
  return test::any_port_config();
}

using test::test_hello;

std::shared_ptr<const PoseFrame> make_pose(uint64_t seq, int64_t capture_ns = 0) {
  auto p = std::make_shared<PoseFrame>();
  p->sequence = seq;
  p->times.capture_ns =
      capture_ns != 0 ? capture_ns : 5'000'000'000 + static_cast<int64_t>(seq) * 1'000'000;
  p->times.published_ns = p->times.capture_ns + 20'000'000;
  for (size_t i = 0; i < p->joints_m.size(); ++i) {
    p->joints_m[i] = static_cast<float>(seq) + static_cast<float>(i) * 0.01f;
  }
  for (size_t i = 0; i < p->limb_directions.size(); ++i) {
    p->limb_directions[i] = -static_cast<float>(i) * 0.5f;
  }
  p->valid = true;
  p->confidence = 0.5f;
  return p;
}

void expect_pose(const Result<PoseFrame>& got, const PoseFrame& want) {
  ASSERT_TRUE(got.ok()) << got.error() << " (waiting for pose " << want.sequence << ")";
  EXPECT_EQ(got.value().sequence, want.sequence);
  EXPECT_EQ(got.value().times.capture_ns, want.times.capture_ns);
  EXPECT_EQ(got.value().times.published_ns, want.times.published_ns);
  EXPECT_EQ(got.value().joints_m, want.joints_m);
  EXPECT_EQ(got.value().limb_directions, want.limb_directions);
  EXPECT_EQ(got.value().valid, want.valid);
  EXPECT_EQ(got.value().confidence, want.confidence);
}

// A connection that never reads: a small receive buffer so the server's writes back up soon.
struct StalledClient {
  asio::io_context io;
  tcp::socket socket{io};
  explicit StalledClient(uint16_t port) {
    socket.open(tcp::v4());
    socket.set_option(asio::socket_base::receive_buffer_size(4096));
    socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  }
};

void receive_every_pose_in_order(Transport transport) {
  PublishConfig config = test_config();
  config.queue_depth = 512;  // the burst below must not overflow a reading client
  PoseServer server(config, test_hello());
  server.start();
  const uint16_t port = transport == Transport::kTcp ? server.tcp_port() : server.json_port();
  auto client = PoseClient::connect("127.0.0.1", port, kTimeout);
  EXPECT_TRUE(client->hello() == test_hello());
  EXPECT_EQ(client->format(), transport == Transport::kTcp ? Format::kBinary : Format::kJson);

  constexpr uint64_t kPoses = 300;
  std::vector<std::shared_ptr<const PoseFrame>> sent;
  for (uint64_t i = 0; i < kPoses; ++i) {
    sent.push_back(make_pose(1000 + i));
    server.publish(sent.back());
  }
  for (uint64_t i = 0; i < kPoses; ++i) {
    expect_pose(client->read_pose(kTimeout), *sent[i]);
    if (testing::Test::HasFatalFailure()) return;
  }
  PipelineStatus status;
  status.state = "running";
  status.source = "test";
  status.drops["stale"] = 4;
  server.publish_status(status);
  const auto message = client->read(kTimeout);
  ASSERT_TRUE(message.ok()) << message.error();
  const auto* got = std::get_if<PipelineStatus>(&message.value());
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got->state, "running");
  EXPECT_EQ(got->drops.at("stale"), 4u);
  EXPECT_EQ(got->clients, 1u) << "the server fills in its own client count";

  const ServerStats stats = server.stats();
  ASSERT_EQ(stats.per_client.size(), 1u);
  EXPECT_EQ(stats.per_client[0].poses_sent, kPoses);
  EXPECT_EQ(stats.per_client[0].poses_dropped, 0u);
}

TEST(PoseServer, BinaryClientGetsHelloThenEveryPoseInOrder) {
  receive_every_pose_in_order(Transport::kTcp);
}

TEST(PoseServer, JsonLinesClientGetsHelloThenEveryPoseInOrder) {
  receive_every_pose_in_order(Transport::kJsonLines);
}

TEST(PoseServer, PingIsAnsweredAndSubscribeSwitchesFormatAndLimitsRate) {
  PublishConfig config = test_config();
  config.queue_depth = 256;  // the burst of 101 poses below must all reach the rate limiter
  PoseServer server(config, test_hello());
  server.start();
  auto client = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  ASSERT_EQ(client->format(), Format::kBinary);
  ASSERT_TRUE(client->send(PingMessage{77}, Format::kBinary, kTimeout));
  auto pong = client->read(kTimeout);
  ASSERT_TRUE(pong.ok()) << pong.error();
  ASSERT_TRUE(std::holds_alternative<PongMessage>(pong.value()));
  EXPECT_EQ(std::get<PongMessage>(pong.value()).token, 77u);

  // JSON may be sent on the binary port too; the answer switches to JSON, starting with a hello.
  ASSERT_TRUE(
      client->send(SubscribeMessage{Format::kJson, 10.0f, false, {}}, Format::kJson, kTimeout));
  auto hello = client->read(kTimeout);
  ASSERT_TRUE(hello.ok()) << hello.error();
  EXPECT_TRUE(std::holds_alternative<HelloMessage>(hello.value()));
  EXPECT_EQ(client->format(), Format::kJson);
  // The pong proves the subscribe was applied before the poses below are published.
  ASSERT_TRUE(client->send(PingMessage{78}, Format::kJson, kTimeout));
  pong = client->read(kTimeout);
  ASSERT_TRUE(pong.ok() && std::holds_alternative<PongMessage>(pong.value()));

  // 100 poses 10 ms apart (100 Hz) at a 10 Hz limit: every tenth gets through; status is off.
  for (uint64_t i = 0; i < 100; ++i) {
    server.publish(make_pose(i, 1'000'000'000 + static_cast<int64_t>(i) * 10'000'000));
    if (i == 50) server.publish_status(PipelineStatus{});
  }
  server.publish(make_pose(1000, 1'000'000'000 + 100 * 10'000'000));
  std::vector<uint64_t> got;
  for (;;) {
    auto message = client->read(kTimeout);
    ASSERT_TRUE(message.ok()) << message.error();
    ASSERT_TRUE(std::holds_alternative<PoseFrame>(message.value()))
        << "no status after status=false";
    EXPECT_EQ(client->format(), Format::kJson);
    got.push_back(std::get<PoseFrame>(message.value()).sequence);
    if (got.back() == 1000) break;
  }
  EXPECT_EQ(got, (std::vector<uint64_t>{0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 1000}));
  const ServerStats stats = server.stats();
  ASSERT_EQ(stats.per_client.size(), 1u);
  EXPECT_EQ(stats.per_client[0].poses_rate_limited, 90u);
  EXPECT_EQ(stats.per_client[0].format, Format::kJson);
}

TEST(PoseServer, StalledClientDoesNotBlockThePublisherOrAnotherClient) {
  PublishConfig config = test_config();
  config.queue_depth = 4;
  PoseServer server(config, test_hello());
  server.start();
  auto reader = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  StalledClient stalled(server.tcp_port());
  ASSERT_TRUE(server.wait_for_clients(2, kTimeout));

  // Lock-step with the reading client: each pose must reach it while the stalled one backs up
  // far past its queue and socket buffers (about 64 KiB, some 150 binary poses).
  constexpr uint64_t kPoses = 3000;
  auto slowest_publish = std::chrono::nanoseconds(0);
  for (uint64_t i = 0; i < kPoses; ++i) {
    const auto pose = make_pose(i);
    const auto t0 = std::chrono::steady_clock::now();
    server.publish(pose);
    slowest_publish = std::max(slowest_publish, std::chrono::steady_clock::now() - t0);
    expect_pose(reader->read_pose(kTimeout), *pose);
    if (HasFatalFailure()) return;
  }
  // publish() only takes a mutex and posts; a blocking write would take the full timeout.
  EXPECT_LT(slowest_publish, 100ms);

  const ServerStats stats = server.stats();
  ASSERT_EQ(stats.per_client.size(), 2u);
  const ClientStats& a = stats.per_client[0];
  const ClientStats& b = stats.per_client[1];
  const ClientStats& good = a.poses_dropped < b.poses_dropped ? a : b;
  const ClientStats& slow = a.poses_dropped < b.poses_dropped ? b : a;
  // The last write's completion may not have been counted yet when the snapshot was taken.
  EXPECT_GE(good.poses_sent + 1, kPoses);
  EXPECT_EQ(good.poses_dropped, 0u);
  EXPECT_GT(slow.poses_dropped, kPoses / 2) << "sent " << slow.poses_sent;
  EXPECT_LE(slow.poses_sent + slow.poses_dropped, kPoses);
  EXPECT_GE(slow.poses_sent + slow.poses_dropped + config.queue_depth + 1, kPoses)
      << "every pose is sent, dropped, queued or in flight";
}

TEST(PoseServer, AClientThatFlipsFormatsWithoutReadingCannotGrowItsQueue) {
  // Each format change queues a hello; a client that never reads once made the server's memory
  // grow with every subscribe (2,000,000 of them: 5 MB to 54 MB).
  PublishConfig config = test_config();
  config.queue_depth = 8;
  PoseServer server(config, test_hello());
  server.start();
  StalledClient stalled(server.tcp_port());
  ASSERT_TRUE(server.wait_for_clients(1, kTimeout));
  constexpr int kSubscribes = 20000;
  std::string burst;
  for (int i = 0; i < kSubscribes / 2; ++i) {
    burst +=
        "{\"type\":\"subscribe\",\"format\":\"json\"}\n"
        "{\"type\":\"subscribe\",\"format\":\"binary\"}\n"
        "{\"type\":\"ping\",\"token\":1}\n";
  }
  asio::write(stalled.socket, asio::buffer(burst));
  for (uint64_t i = 0; i < 100; ++i)
    server.publish(make_pose(i));
  ClientStats client;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  do {
    std::this_thread::sleep_for(10ms);
    const ServerStats stats = server.stats();
    ASSERT_EQ(stats.per_client.size(), 1u);
    client = stats.per_client[0];
    // At most queue_depth poses and one each of hello, status, frame, pong, error.
    ASSERT_LE(client.queued, config.queue_depth + 5u)
        << "after " << client.messages_received << " messages";
  } while ((client.messages_received < 3u * kSubscribes / 2 || client.poses_dropped == 0) &&
           std::chrono::steady_clock::now() < deadline);
  EXPECT_EQ(client.messages_received, 3u * kSubscribes / 2);
  EXPECT_EQ(client.format, Format::kBinary);
}

TEST(PoseServer, ClientsOverTheLimitAreRefusedWithAMessage) {
  PublishConfig config = test_config();
  config.max_clients = 2;
  PoseServer server(config, test_hello());
  server.start();
  auto first = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  auto second = PoseClient::connect("127.0.0.1", server.json_port(), kTimeout);
  try {
    PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
    FAIL() << "a third client was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("client limit of 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("client_limit"), std::string::npos) << e.what();
  }
  EXPECT_EQ(server.stats().refused, 1u);
  EXPECT_EQ(server.client_count(), 2u);

  // The refusal costs the others nothing, and a slot freed is a slot available.
  server.publish(make_pose(1));
  expect_pose(first->read_pose(kTimeout), *make_pose(1));
  expect_pose(second->read_pose(kTimeout), *make_pose(1));
  second->close();
  // A FIN may be a half close: the slot is freed when the next pose meets the reset.
  server.publish(make_pose(2));
  expect_pose(first->read_pose(kTimeout), *make_pose(2));
  ASSERT_TRUE(server.wait_for_clients_at_most(1, kTimeout));
  auto third = PoseClient::connect("127.0.0.1", server.json_port(), kTimeout);
  server.publish(make_pose(3));
  expect_pose(third->read_pose(kTimeout), *make_pose(3));
}

TEST(PoseServer, GarbageFromAClientDropsThatClientOnly) {
  PoseServer server(test_config(), test_hello());
  server.start();
  auto good = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  auto http = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  auto bad_json = PoseClient::connect("127.0.0.1", server.json_port(), kTimeout);
  auto too_long = PoseClient::connect("127.0.0.1", server.json_port(), kTimeout);
  ASSERT_TRUE(http->send_raw("GET / HTTP/1.1\r\nHost: x\r\n\r\n", kTimeout));
  ASSERT_TRUE(bad_json->send_raw("{\"type\":\"subscribe\",\"format\":\"xml\"}\n", kTimeout));
  ASSERT_TRUE(
      too_long->send_raw("{\"type\":\"ping\",\"pad\":\"" + std::string(2000, 'x'), kTimeout));

  for (PoseClient* client : {http.get(), bad_json.get(), too_long.get()}) {
    auto message = client->read(kTimeout);
    ASSERT_TRUE(message.ok()) << message.error();
    const auto* error = std::get_if<ErrorMessage>(&message.value());
    ASSERT_NE(error, nullptr) << "the server says why before it hangs up";
    EXPECT_EQ(error->code, ErrorCode::kBadMessage);
    EXPECT_FALSE(error->message.empty());
    const auto after = client->read(kTimeout);
    EXPECT_EQ(after.error(), "closed");
  }
  ASSERT_TRUE(server.wait_for_clients_at_most(1, kTimeout));
  EXPECT_EQ(server.stats().bad_clients, 3u);
  server.publish(make_pose(9));
  expect_pose(good->read_pose(kTimeout), *make_pose(9));
}

// A client that writes its subscribe and then half-closes, as `printf ... | nc -N` does.
struct OneShotClient {
  asio::io_context io;
  tcp::socket socket{io};
  asio::streambuf input;
  OneShotClient(uint16_t port, const std::string& send) {
    socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    asio::write(socket, asio::buffer(send));
    socket.shutdown(tcp::socket::shutdown_send);
    const timeval limit{5, 0};
    ::setsockopt(socket.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  }
  // The next JSON line, or "" when the server closed (or nothing came within 5 s).
  std::string line() {
    boost::system::error_code ec;
    asio::read_until(socket, input, '\n', ec);
    if (ec) return "";
    std::istream in(&input);
    std::string text;
    std::getline(in, text);
    return text;
  }
};

TEST(PoseServer, AHalfClosedClientIsServedUntilItCloses) {
  PoseServer server(test_config(), test_hello());
  server.start();
  OneShotClient client(server.json_port(), "{\"type\":\"subscribe\",\"format\":\"json\"}\n");
  ASSERT_NE(client.line().find("\"hello\""), std::string::npos);
  ASSERT_TRUE(server.wait_for_clients(1, kTimeout));
  for (uint64_t seq = 1; seq <= 3; ++seq) {
    server.publish(make_pose(seq));
    const std::string line = client.line();
    ASSERT_NE(line.find("\"pose\""), std::string::npos) << line;
    EXPECT_NE(line.find("\"seq\":" + std::to_string(seq)), std::string::npos) << line;
  }
  EXPECT_EQ(server.client_count(), 1u);
  EXPECT_EQ(server.stats().per_client.at(0).messages_received, 1u);  // its subscribe counted
}

TEST(PoseServer, AClosedClientIsReclaimedAtTheNextMessageItWouldGet) {
  PoseServer server(test_config(), test_hello());
  server.start();
  auto gone = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  auto stays = PoseClient::connect("127.0.0.1", server.tcp_port(), kTimeout);
  ASSERT_TRUE(server.wait_for_clients(2, kTimeout));
  gone->close();
  // Its FIN alone could be a half close; the reset that answers the next pose is not.
  server.publish(make_pose(1));
  ASSERT_TRUE(server.wait_for_clients_at_most(1, kTimeout)) << server.client_count();
  expect_pose(stays->read_pose(kTimeout), *make_pose(1));
}

TEST(PoseServer, AMessageCutOffByTheEndOfTheInputIsRefused) {
  PoseServer server(test_config(), test_hello());
  server.start();
  OneShotClient client(server.json_port(), "{\"type\":\"subscribe\",\"form");
  ASSERT_NE(client.line().find("\"hello\""), std::string::npos);
  const std::string error = client.line();
  EXPECT_NE(error.find("\"bad_message\""), std::string::npos) << error;
  EXPECT_NE(error.find("cut off"), std::string::npos) << error;
  EXPECT_EQ(client.line(), "");  // then closed
  EXPECT_EQ(server.stats().bad_clients, 1u);
}

TEST(PoseServer, StopWithConnectedClientsReturnsPromptlyAndSaysGoodbye) {
  PublishConfig config = test_config();
  config.drain_timeout_ms = 300;
  auto server = std::make_unique<PoseServer>(config, test_hello());
  server->start();
  auto reader = PoseClient::connect("127.0.0.1", server->json_port(), kTimeout);
  StalledClient stalled(server->tcp_port());
  ASSERT_TRUE(server->wait_for_clients(2, kTimeout));
  // Lock-step with the reader, so the stalled client backs up well past its socket buffers.
  for (uint64_t i = 0; i < 1000; ++i) {
    server->publish(make_pose(i));
    ASSERT_TRUE(reader->read_pose(kTimeout).ok());
  }
  const ServerStats before = server->stats();
  ASSERT_EQ(before.per_client.size(), 2u);
  ASSERT_GT(before.per_client[0].poses_dropped + before.per_client[1].poses_dropped, 0u);
  for (uint64_t i = 0; i < 5; ++i)
    server->publish(make_pose(1000 + i));  // queued for the reader
  const auto t0 = std::chrono::steady_clock::now();
  server->stop();
  const auto took = std::chrono::steady_clock::now() - t0;
  EXPECT_LT(took, 2s) << "a client that never reads is cut off after drain_timeout_ms";

  // The reading client gets what was queued, then the goodbye, then the end of the stream.
  std::vector<uint64_t> drained;
  bool said_goodbye = false;
  for (;;) {
    const auto message = reader->read(kTimeout);
    if (!message.ok()) {
      EXPECT_EQ(message.error(), "closed");
      break;
    }
    if (const auto* pose = std::get_if<PoseFrame>(&message.value())) {
      EXPECT_FALSE(said_goodbye) << "nothing after the goodbye";
      drained.push_back(pose->sequence);
    }
    if (const auto* error = std::get_if<ErrorMessage>(&message.value())) {
      EXPECT_EQ(error->code, ErrorCode::kShuttingDown);
      said_goodbye = true;
    }
  }
  EXPECT_EQ(drained, (std::vector<uint64_t>{1000, 1001, 1002, 1003, 1004}));
  EXPECT_TRUE(said_goodbye);
  EXPECT_THROW(PoseClient::connect("127.0.0.1", server->tcp_port(), 1s), std::runtime_error);
  server.reset();  // destructor after stop() is a no-op
}

TEST(PoseServer, StartFailsWithAClearMessageWhenThePortIsTaken) {
  PoseServer first(test_config(), test_hello());
  first.start();
  PublishConfig config = test_config();
  config.tcp_port = first.tcp_port();
  PoseServer second(config, test_hello());
  try {
    second.start();
    FAIL() << "two servers bound one port";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("127.0.0.1:" + std::to_string(first.tcp_port())), std::string::npos)
        << what;
    EXPECT_NE(what.find("in use"), std::string::npos) << what;
  }
}

TEST(PoseServer, DisabledServersAreNotStartedAndPublishingWithoutClientsIsCheap) {
  PublishConfig config = test_config();
  config.json_enabled = false;
  config.websocket_enabled = false;
  PoseServer server(config, test_hello());
  server.start();
  EXPECT_NE(server.tcp_port(), 0);
  EXPECT_EQ(server.json_port(), 0);
  EXPECT_EQ(server.websocket_port(), 0);
  for (uint64_t i = 0; i < 1000; ++i)
    server.publish(make_pose(i));
  server.publish(nullptr);  // ignored
  EXPECT_EQ(server.stats().poses_published, 1000u);
}

}  // namespace
}  // namespace ego3dpose::publish
