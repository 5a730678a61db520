#pragma once
// Streams poses to network clients: binary TCP, JSON lines over TCP, and WebSocket JSON
// (docs/protocol.md). Built in the Beast chat-multi shape (STYLE 13): one io_context thread owns
// every socket; each message is serialised once per encoding and shared by all clients; each
// client has one write in flight and a bounded queue where the newest pose wins.
//
// Thread contract: publish(), publish_status(), wants_preview(), publish_preview(), stats(),
// client_count(), frame_viewers(), wait_for_clients() and wait_for_clients_at_most() are
// thread-safe and may be called from any thread; the publish calls never block on the network
// (they hand the value to the io thread through a short mutex-guarded list). start() and stop()
// are called once each by the owner, not concurrently with each other. The io thread is the
// implicit strand of every session.

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <ego3dpose/core/pose_frame.hpp>
#include <ego3dpose/publish/publish_config.hpp>
#include <ego3dpose/publish/wire.hpp>

namespace ego3dpose::publish {

enum class Transport : uint8_t { kTcp, kJsonLines, kWebSocket };
const char* transport_name(Transport transport);

struct ClientStats {
  std::string peer;  // "address:port"
  Transport transport = Transport::kTcp;
  Format format = Format::kBinary;
  uint64_t poses_sent = 0;
  uint64_t poses_dropped = 0;       // queue full: the oldest queued pose was discarded
  uint64_t poses_rate_limited = 0;  // skipped by the client's max_rate_hz
  uint64_t bytes_sent = 0;
  uint64_t messages_received = 0;  // pings and subscribes handled
  // Messages waiting to be written: at most queue_depth poses plus one of each other kind
  // (hello, status, preview frame, pong, error), whatever the client sends or fails to read.
  uint64_t queued = 0;
};

struct ServerStats {
  uint32_t clients = 0;           // connected and counted against max_clients
  uint32_t pending_requests = 0;  // HTTP requests (WebSocket port) not yet answered or upgraded
  uint64_t accepted = 0;
  uint64_t refused = 0;          // a client limit was reached (any of the three below)
  uint64_t refused_address = 0;  // of which: the host's max_clients_per_address
  uint64_t refused_port = 0;     // of which: the slots other ports keep (reserved_clients_per_port)
  uint64_t bad_clients = 0;      // dropped for sending garbage
  uint64_t stalled = 0;          // cut off: a write waited write_timeout_ms for the client to read
  uint64_t evicted = 0;          // cut off while stalled, to give a new client its slot
  uint64_t requests_cut = 0;     // pending requests cut off to make room for newer ones
  uint64_t handshake_timeouts = 0;    // requests not complete within handshake_timeout_ms
  uint64_t log_lines_suppressed = 0;  // repeated connection warnings held back (rate limit)
  uint64_t poses_published = 0;       // handed to publish()
  uint64_t handoff_drops = 0;         // dropped before the io thread saw them (it fell behind)
  std::vector<ClientStats> per_client;
};

// The counters of ServerStats that status messages carry ("connections" in docs/protocol.md).
std::map<std::string, uint64_t> connection_counters(const ServerStats& stats);

class ServerCore;

class PoseServer {
 public:
  // `hello` is what every client receives first (make_hello(unrealego_skeleton(), ...)).
  PoseServer(PublishConfig config, HelloMessage hello);
  ~PoseServer();  // stop()
  PoseServer(const PoseServer&) = delete;
  PoseServer& operator=(const PoseServer&) = delete;

  // Binds the enabled servers and starts the io thread. Throws std::runtime_error naming the
  // address, port and reason when a port cannot be bound.
  void start();
  // Stops accepting, lets each client receive what is queued and a "shutting_down" error
  // message, then closes; a client that does not read is cut off after drain_timeout_ms.
  // Idempotent; returns once the io thread has exited.
  void stop();

  void publish(std::shared_ptr<const PoseFrame> pose);
  // Status messages are coalesced: only the newest one not yet sent is kept. Its `clients`
  // field is replaced by this server's client count.
  void publish_status(const PipelineStatus& status);
  // Preview frames for the viewer page: wants_preview() says whether a viewer is subscribed and
  // the frame captured at `capture_ns` is due (publish.preview_rate_hz, over all viewers); only
  // then is a PreviewFrame worth making and handing to publish_preview() (coalesced: a viewer
  // that is behind gets the newest). Called from the inference thread.
  bool wants_preview(int64_t capture_ns);
  void publish_preview(std::shared_ptr<const PreviewFrame> preview);
  // WebSocket clients subscribed to preview frames.
  uint32_t frame_viewers() const;

  // Bound ports after start() (the real one when the config asked for port 0); 0 if disabled.
  uint16_t tcp_port() const;
  uint16_t json_port() const;
  uint16_t websocket_port() const;

  uint32_t client_count() const;
  // Waits until at least `count` clients are connected (hello queued); false on timeout.
  bool wait_for_clients(uint32_t count, std::chrono::milliseconds timeout) const;
  // Waits until at most `count` clients are connected; false on timeout.
  bool wait_for_clients_at_most(uint32_t count, std::chrono::milliseconds timeout) const;
  // A consistent snapshot, taken on the io thread (waits for it, at most about a second).
  ServerStats stats() const;

  const PublishConfig& config() const;

 private:
  std::unique_ptr<ServerCore> core_;
};

}  // namespace ego3dpose::publish
