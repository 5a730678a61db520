// `ego3dpose bench clients [--duration S] [--attacker ADDR] ...`: the pose server (the daemon's
// PoseServer, default publish settings) streaming 30 poses/s while hostile clients attack it
// (issue 38): sockets that never send nor read, clients that subscribe and never read, and a
// slowloris of HTTP requests that never end, all reconnecting as soon as they are cut off. A
// witness client on the JSON port times every pose, and fresh clients try each port (binary,
// JSON lines, WebSocket stream, viewer page) in turn, twenty a second. Reports the witness's rate
// and largest gap, fresh-client success per port, resident memory before and after, and the log's
// growth: the figures of docs/reliability.md "Clients that attack".
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <nlohmann/json.hpp>
#include <poll.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/base_sink.h>
#include <sys/socket.h>
#include <unistd.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/clock.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/model_bench.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/pose_server.hpp>

#include "commands.hpp"
#include "daemon.hpp"

namespace ego3dpose::app {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

struct BenchClientsArgs {
  double duration_s = 30;
  double settle_s = 5;  // reported apart: the attack's first seconds
  std::string attacker = "127.0.0.66";
  int stalled = 16;           // connect, never send, never read
  int never_reading = 20;     // subscribe (or upgrade), never read
  int slowloris = 200;        // HTTP headers dripped, never ended
  double fresh_rate_hz = 20;  // over the four kinds in turn
  bool reconnect = true;      // attackers reconnect once cut off (false: each socket once)
  std::string viewer_root;
  std::string json;
};

size_t rss_kib() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stoul(line.substr(6));
  return 0;
}

// Counts what the publisher would write to the journal, instead of writing it.
class CountingSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::atomic<uint64_t> bytes{0}, lines{0};

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t formatted;
    formatter_->format(msg, formatted);
    bytes += formatted.size();
    ++lines;
  }
  void flush_() override {}
};

// A blocking loopback connection from `source`; -1 on failure. Reads time out after `timeout`.
int connect_from(const std::string& source, uint16_t port, std::chrono::milliseconds timeout) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in local{};
  local.sin_family = AF_INET;
  ::inet_pton(AF_INET, source.c_str(), &local.sin_addr);
  sockaddr_in remote{};
  remote.sin_family = AF_INET;
  remote.sin_port = htons(port);
  remote.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const timeval limit{static_cast<time_t>(timeout.count() / 1000),
                      static_cast<suseconds_t>((timeout.count() % 1000) * 1000)};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &limit, sizeof limit);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0 ||
      ::connect(fd, reinterpret_cast<sockaddr*>(&remote), sizeof remote) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool send_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<size_t>(n));
  }
  return true;
}

// Reads until `done(received)` or the connection ends or times out.
template <typename Done>
bool read_until(int fd, std::string& received, Done done) {
  char buffer[4096];
  while (!done(received)) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) return false;
    received.append(buffer, static_cast<size_t>(n));
  }
  return true;
}

std::string upgrade_request(uint16_t port) {
  return fmt::format(
      "GET / HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
      port);
}

// One attempt of a fresh client; true if it was served (a hello, or a viewer page answer).
enum class FreshKind { kBinary, kJson, kWebSocket, kViewer };
constexpr const char* kFreshNames[] = {"binary (tcp)", "json-lines", "websocket", "viewer page"};

bool fresh_client_served(FreshKind kind, const publish::PoseServer& server) {
  const uint16_t port = kind == FreshKind::kBinary ? server.tcp_port()
                        : kind == FreshKind::kJson ? server.json_port()
                                                   : server.websocket_port();
  const int fd = connect_from("127.0.0.1", port, 2000ms);
  if (fd < 0) return false;
  std::string received;
  bool served = false;
  if (kind == FreshKind::kBinary || kind == FreshKind::kJson) {
    read_until(fd, received, [](const std::string& r) {
      const auto scan =
          publish::scan_server_stream(reinterpret_cast<const uint8_t*>(r.data()), r.size());
      return scan.status != publish::ScanStatus::kNeedMore;
    });
    const auto scan = publish::scan_server_stream(reinterpret_cast<const uint8_t*>(received.data()),
                                                  received.size());
    served = scan.status == publish::ScanStatus::kMessage && scan.message &&
             std::holds_alternative<publish::HelloMessage>(*scan.message);
  } else if (kind == FreshKind::kWebSocket) {
    // The 101, then the first text frame, which must be the hello.
    served = send_all(fd, upgrade_request(port)) &&
             read_until(fd, received,
                        [](const std::string& r) {
                          return r.find("\"type\":\"hello\"") != std::string::npos ||
                                 r.find("client_limit") != std::string::npos;
                        }) &&
             received.rfind("HTTP/1.1 101", 0) == 0 &&
             received.find("client_limit") == std::string::npos;
  } else {
    served =
        send_all(fd, "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n") &&
        read_until(fd, received,
                   [](const std::string& r) { return r.find("\r\n\r\n") != std::string::npos; }) &&
        received.rfind("HTTP/1.1 200", 0) == 0;
  }
  ::close(fd);
  return served;
}

// The hostile host: every socket reconnects (after 50 ms) once the server cuts it off.
class Attack {
 public:
  Attack(const BenchClientsArgs& args, const publish::PoseServer& server)
      : args_(args), server_(server) {
    const uint16_t ports[3] = {server.tcp_port(), server.json_port(), server.websocket_port()};
    for (int i = 0; i < args.stalled; ++i)
      sockets_.push_back({Role::kStalled, ports[i % 3]});
    for (int i = 0; i < args.never_reading; ++i)
      sockets_.push_back({Role::kNeverReads, ports[i % 3]});
    for (int i = 0; i < args.slowloris; ++i)
      sockets_.push_back({Role::kSlowloris, ports[2]});
  }
  ~Attack() { stop(); }

  void start() {
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
    for (Socket& s : sockets_)
      if (s.fd >= 0) ::close(s.fd);
    sockets_.clear();
  }
  uint64_t connections() const { return connections_.load(); }

 private:
  enum class Role { kStalled, kNeverReads, kSlowloris };
  struct Socket {
    Role role;
    uint16_t port;
    int fd = -1;
    bool opened = false;
    Clock::time_point next_action{};
  };

  void open(Socket& s, Clock::time_point now) {
    s.fd = connect_from(args_.attacker, s.port, 1000ms);
    s.opened = true;
    s.next_action = now + 50ms;
    if (s.fd < 0) return;
    ++connections_;
    int small = 4096;  // a client that does not read: its window closes soon
    ::setsockopt(s.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    if (s.role == Role::kNeverReads) {
      const std::string hello = s.port == server_.websocket_port()
                                    ? upgrade_request(s.port)
                                    : std::string("{\"type\":\"subscribe\",\"status\":true}\n");
      send_all(s.fd, hello);
    } else if (s.role == Role::kSlowloris) {
      send_all(s.fd, "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n");
      s.next_action = now + 1s;
    }
  }

  void run() {
    std::vector<pollfd> fds;
    while (running_) {
      const auto now = Clock::now();
      for (Socket& s : sockets_) {
        if (s.fd < 0) {
          if (now >= s.next_action && (args_.reconnect || !s.opened)) open(s, now);
        } else if (s.role == Role::kSlowloris && now >= s.next_action) {
          // One more header line, never the blank line that ends the request.
          if (!send_all(s.fd, "X-Drip: 1\r\n")) {
            ::close(s.fd);
            s.fd = -1;
          }
          s.next_action = now + 1s;
        }
      }
      // A cut-off socket shows as an error or hang-up (we never read, so a FIN too).
      fds.clear();
      for (const Socket& s : sockets_)
        fds.push_back({s.fd, static_cast<short>(POLLRDHUP), 0});
      ::poll(fds.data(), fds.size(), 20);
      for (size_t i = 0; i < fds.size(); ++i) {
        if (fds[i].fd >= 0 && (fds[i].revents & (POLLERR | POLLHUP | POLLRDHUP)) != 0) {
          ::close(sockets_[i].fd);
          sockets_[i].fd = -1;
          sockets_[i].next_action = Clock::now() + 50ms;
        }
      }
    }
  }

  const BenchClientsArgs& args_;
  const publish::PoseServer& server_;
  std::vector<Socket> sockets_;
  std::atomic<bool> running_{true};
  std::atomic<uint64_t> connections_{0};
  std::thread thread_;
};

// What the witness saw: pose arrival times.
struct Witness {
  std::mutex mutex;
  std::vector<Clock::time_point> arrivals;
};

struct Window {
  double from_s, to_s;
};

struct WitnessFigures {
  double rate = 0, largest_gap_ms = 0;
};

WitnessFigures witness_in(const std::vector<Clock::time_point>& arrivals, Clock::time_point t0,
                          Window window) {
  WitnessFigures f;
  const Clock::time_point from = t0 + std::chrono::duration_cast<Clock::duration>(
                                          std::chrono::duration<double>(window.from_s));
  const Clock::time_point to =
      t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(window.to_s));
  std::vector<Clock::time_point> in;
  for (const auto& t : arrivals)
    if (t >= from && t < to) in.push_back(t);
  f.rate = static_cast<double>(in.size()) / (window.to_s - window.from_s);
  Clock::time_point previous = from;
  for (const auto& t : in) {
    f.largest_gap_ms =
        std::max(f.largest_gap_ms, std::chrono::duration<double, std::milli>(t - previous).count());
    previous = t;
  }
  f.largest_gap_ms =
      std::max(f.largest_gap_ms, std::chrono::duration<double, std::milli>(to - previous).count());
  return f;
}

std::shared_ptr<const PoseFrame> pose_for(uint64_t seq, std::mt19937& rng) {
  auto p = std::make_shared<PoseFrame>();
  std::uniform_real_distribution<float> metres(-0.9f, 0.9f);
  p->sequence = seq;
  p->times.capture_ns = monotonic_now_ns();
  p->times.published_ns = p->times.capture_ns + 20'000'000;
  for (float& v : p->joints_m)
    v = metres(rng);
  for (float& v : p->limb_directions)
    v = metres(rng);
  p->valid = true;
  p->confidence = 0.8f;
  return p;
}

void run(const BenchClientsArgs& args) {
  const double gemm = model::gemm_gflops(512, 1);
  publish::PublishConfig config;  // the defaults users get, on free ports
  config.tcp_port = 0;
  config.json_port = 0;
  config.websocket_port = 0;
  config.viewer_root = args.viewer_root.empty() ? default_viewer_root() : args.viewer_root;
  auto sink = std::make_shared<CountingSink>();
  auto publish_log = log::get("publish");
  sink->set_formatter(std::make_unique<spdlog::pattern_formatter>());  // spdlog's default lines
  const auto journal = publish_log->sinks();
  publish_log->sinks() = {sink};

  publish::PoseServer server(config,
                             publish::make_hello(unrealego_skeleton(), "ego3dpose bench clients"));
  server.start();
  std::atomic<bool> running{true};
  std::thread feeder([&] {  // 30 poses/s and a status each second, as the daemon publishes
    std::mt19937 rng(7);
    auto next = Clock::now();
    for (uint64_t seq = 0; running; ++seq) {
      server.publish(pose_for(seq, rng));
      if (seq % 30 == 0) {
        PipelineStatus status;
        status.state = "running";
        status.source = "bench clients";
        status.frames_in_per_s = status.frames_out_per_s = 30;
        server.publish_status(status);
      }
      next += std::chrono::nanoseconds(33'333'333);
      std::this_thread::sleep_until(next);
    }
  });
  Witness witness;
  std::thread witness_thread([&] {
    auto client = publish::PoseClient::connect("127.0.0.1", server.json_port(), 5s);
    while (running) {
      const auto pose = client->read_pose(1s);
      if (!pose.ok()) {
        if (pose.error() == "timeout") continue;
        std::cerr << "witness: " << pose.error() << "\n";
        return;
      }
      std::lock_guard<std::mutex> lock(witness.mutex);
      witness.arrivals.push_back(Clock::now());
    }
  });

  std::this_thread::sleep_for(3s);  // warm-up: the witness alone
  const size_t rss_before = rss_kib();
  const uint64_t log_bytes_before = sink->bytes.load();
  const auto t0 = Clock::now();
  Attack attack(args, server);
  attack.start();

  struct Tally {
    uint64_t tried = 0, served = 0;
  };
  Tally settle[4], steady[4];
  const auto period = std::chrono::duration<double>(1.0 / args.fresh_rate_hz);
  const Clock::time_point end = t0 + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(args.duration_s));
  auto next = t0 + std::chrono::milliseconds(200);
  for (int i = 0; Clock::now() < end; ++i) {
    std::this_thread::sleep_until(next);
    next += std::chrono::duration_cast<Clock::duration>(period);
    const auto kind = static_cast<FreshKind>(i % 4);
    const bool served = fresh_client_served(kind, server);
    const double at = std::chrono::duration<double>(Clock::now() - t0).count();
    Tally& tally = (at < args.settle_s ? settle : steady)[static_cast<int>(kind)];
    ++tally.tried;
    tally.served += served ? 1 : 0;
  }
  const double attack_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const size_t rss_after = rss_kib();
  const uint64_t log_bytes = sink->bytes.load() - log_bytes_before;
  const publish::ServerStats stats = server.stats();
  const uint64_t attacker_connections = attack.connections();
  attack.stop();
  running = false;
  feeder.join();
  witness_thread.join();
  server.stop();
  publish_log->sinks() = journal;

  std::vector<Clock::time_point> arrivals;
  {
    std::lock_guard<std::mutex> lock(witness.mutex);
    arrivals = witness.arrivals;
  }
  const WitnessFigures during = witness_in(arrivals, t0, {0.0, attack_s});
  const WitnessFigures steady_witness = witness_in(arrivals, t0, {args.settle_s, attack_s});
  const double log_kb_per_min = static_cast<double>(log_bytes) / 1024.0 / (attack_s / 60.0);

  std::cout << fmt::format(
      "bench clients: {:.0f} s of attack from {} ({} sockets that never send nor read, {} that "
      "never read, {} slowloris requests; {}; {} connections in all), default publish "
      "settings\nthis machine: 512^2 fp32 GEMM {:.1f} GFLOP/s with 1 thread\n",
      attack_s, args.attacker, args.stalled, args.never_reading, args.slowloris,
      args.reconnect ? "each reconnecting 50 ms after it is cut off" : "each connecting once",
      attacker_connections, gemm);
  std::cout << fmt::format(
      "witness (json-lines, 30 poses/s published): {:.2f} poses/s, largest gap {:.1f} ms over "
      "the whole attack; {:.2f} poses/s, largest gap {:.1f} ms after the first {:.0f} s\n",
      during.rate, during.largest_gap_ms, steady_witness.rate, steady_witness.largest_gap_ms,
      args.settle_s);
  nlohmann::json report;
  double worst_steady = 100.0;
  for (int k = 0; k < 4; ++k) {
    const auto pct = [](const Tally& t) {
      return t.tried == 0 ? 100.0
                          : 100.0 * static_cast<double>(t.served) / static_cast<double>(t.tried);
    };
    worst_steady = std::min(worst_steady, pct(steady[k]));
    std::cout << fmt::format(
        "fresh {:<13} first {:.0f} s: {:>3}/{:<3} {:5.1f} %   after: {:>4}/{:<4} {:5.1f} %\n",
        kFreshNames[k], args.settle_s, settle[k].served, settle[k].tried, pct(settle[k]),
        steady[k].served, steady[k].tried, pct(steady[k]));
    report["fresh"][kFreshNames[k]] = {{"settle_served", settle[k].served},
                                       {"settle_tried", settle[k].tried},
                                       {"served", steady[k].served},
                                       {"tried", steady[k].tried}};
  }
  std::cout << fmt::format(
      "RSS {:.1f} MB before, {:.1f} MB after ({:+.2f} MB); log {:.1f} KB/min ({} lines, {} held "
      "back by the rate limit)\n",
      static_cast<double>(rss_before) / 1024.0, static_cast<double>(rss_after) / 1024.0,
      (static_cast<double>(rss_after) - static_cast<double>(rss_before)) / 1024.0, log_kb_per_min,
      sink->lines.load(), stats.log_lines_suppressed);
  std::cout << fmt::format(
      "server: accepted {}, refused {} (per address {}, port budget {}), stalled {} (evicted {}), "
      "requests cut {}, handshake timeouts {}, bad {}\n",
      stats.accepted, stats.refused, stats.refused_address, stats.refused_port, stats.stalled,
      stats.evicted, stats.requests_cut, stats.handshake_timeouts, stats.bad_clients);
  const bool ok = worst_steady >= 99.0 && steady_witness.rate >= 29.5 &&
                  steady_witness.largest_gap_ms <= 100.0 &&
                  static_cast<double>(rss_after) - static_cast<double>(rss_before) < 5 * 1024.0 &&
                  log_kb_per_min < 100.0;
  std::cout << fmt::format(
      "targets (issue 38; after the first {:.0f} s): fresh >= 99 % on each port, witness >= 29.5 "
      "poses/s with no gap over 100 ms, RSS growth < 5 MB, log < 100 KB/min: {}\n",
      args.settle_s, ok ? "met" : "NOT met");

  if (!args.json.empty()) {
    report["attack_s"] = attack_s;
    report["attacker"] = args.attacker;
    report["reconnect"] = args.reconnect;
    report["attacker_connections"] = attacker_connections;
    report["witness"] = {{"rate", during.rate},
                         {"largest_gap_ms", during.largest_gap_ms},
                         {"steady_rate", steady_witness.rate},
                         {"steady_largest_gap_ms", steady_witness.largest_gap_ms}};
    report["rss_kib"] = {{"before", rss_before}, {"after", rss_after}};
    report["log_kb_per_min"] = log_kb_per_min;
    report["connections"] = publish::connection_counters(stats);
    report["gemm_gflops_512_1thread"] = gemm;
    report["targets_met"] = ok;
    write_file_atomically(args.json, report.dump(2) + "\n");
  }
}

}  // namespace

void add_bench_clients_command(CLI::App& app) {
  CLI::App* bench = app.get_subcommand("bench");
  auto args = std::make_shared<BenchClientsArgs>();
  auto* cmd = bench->add_subcommand(
      "clients", "Serve poses while hostile clients attack the server; time a witness client");
  cmd->add_option("--duration", args->duration_s, "Seconds of attack")->capture_default_str();
  cmd->add_option("--settle", args->settle_s, "First seconds of the attack, reported apart")
      ->capture_default_str();
  cmd->add_option("--attacker", args->attacker,
                  "Source address of the hostile host (127.0.0.1: this machine's own processes)")
      ->capture_default_str();
  cmd->add_option("--stalled", args->stalled, "Sockets that never send nor read")
      ->capture_default_str();
  cmd->add_option("--never-reading", args->never_reading, "Clients that subscribe and never read")
      ->capture_default_str();
  cmd->add_option("--slowloris", args->slowloris, "HTTP requests dripped and never ended")
      ->capture_default_str();
  cmd->add_flag("!--no-reconnect", args->reconnect,
                "Attackers connect once each and do not come back when cut off");
  cmd->add_option("--fresh-rate", args->fresh_rate_hz, "Fresh clients per second, over all ports")
      ->capture_default_str();
  cmd->add_option("--viewer-root", args->viewer_root,
                  "The viewer bundle's folder (default: beside the executable)");
  cmd->add_option("--json", args->json, "Also write the figures to this JSON file");
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
