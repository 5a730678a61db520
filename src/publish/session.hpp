#pragma once
// Internals of PoseServer shared by the TCP and WebSocket sessions.
//
// Thread contract: everything here runs on the server's single io thread, except the hand-off
// members of ServerCore marked "any thread".

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <limits>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <spdlog/spdlog.h>

#include <ego3dpose/core/clock.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/publish/pose_server.hpp>

namespace ego3dpose::publish {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using error_code = boost::system::error_code;

// One message, encoded once per format and shared by every client's queue.
struct Outgoing {
  MessageType type = MessageType::kPose;
  std::string binary;
  std::string json;     // ends in '\n'
  int64_t time_ns = 0;  // poses: capture time (for max_rate_hz)
  const std::string& bytes(Format format) const {
    return format == Format::kBinary ? binary : json;
  }
};
using OutgoingPtr = std::shared_ptr<const Outgoing>;

OutgoingPtr make_outgoing(const ServerMessage& message, bool binary, bool json);

class ServerCore;

// Why a session closes once its queue is written.
enum class CloseKind { kRefused, kBadMessage, kTooBig, kShutdown };

// Who is at the other end: "address:port" for logs, and the key per-address limits count by
// (the address; an IPv6 client by its /64, which one host can fill with addresses).
struct Peer {
  std::string text;
  std::string address_key;
};

// Lines that a flood of connections would otherwise repeat without bound; each kind passes a few
// lines per interval and counts the rest (ServerStats::log_lines_suppressed).
enum class LogKind : uint8_t {
  kConnected,
  kLeft,
  kRefused,
  kBadMessage,
  kBadRequest,
  kStalled,
  kRequestCut,
  kAcceptFailed,
  kCount
};

using ego3dpose::monotonic_now_ns;  // core's clock
// Whether a message `since_ns` after the last one sent comes too soon for `rate_hz` (max_rate_hz,
// preview_rate_hz).
bool too_soon_for_rate(int64_t since_ns, float rate_hz);

// One client connection. The base class owns the queue policy; subclasses own the transport.
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(ServerCore& core, Peer peer, Transport transport, Format format);
  virtual ~Session() = default;
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  // Handshake (WebSocket) and the first read; then the subclass calls begin().
  virtual void start() = 0;

  // A pose or a status: queued with the drop policy (newest pose wins, status coalesced).
  void deliver(const OutgoingPtr& message);
  // stop(): queue a "shutting_down" error, close once the queue is written.
  void drain_and_close();
  // Closes the socket now and removes the session (idempotent).
  void finish(const std::string& reason);

  bool open() const { return state_ == State::kOpen; }
  bool holds_slot() const { return holds_slot_; }
  Format format() const { return format_; }
  Transport transport() const { return transport_; }
  const std::string& address_key() const { return peer_.address_key; }
  const std::string& peer() const { return peer_.text; }
  ClientStats stats() const;
  // How long a write has waited without a byte taken by the client (0 when none is waiting):
  // progress is a write completing, or the peer acknowledging more bytes (TCP_INFO).
  int64_t stalled_ns(int64_t now_ns);
  // A write waited write_timeout_ms, or a new client needs this stalled one's slot: cut off now,
  // without a message (it is not reading one), the kernel's unsent bytes discarded.
  void cut_off_stalled(int64_t stalled_for_ns, const char* why);

 protected:
  // Writes one message; the subclass calls on_write_done() when it completes.
  virtual void write_message(std::string_view bytes, bool binary) = 0;
  // After the last message: close gracefully (TCP shutdown, WebSocket close handshake) and
  // call finish() once done.
  virtual void close_transport(CloseKind kind) = 0;
  // Close the socket now (called by finish()).
  virtual void abort_transport() = 0;
  // The socket, for TCP_INFO and SO_LINGER.
  virtual int native_socket() = 0;

  // Subclass hooks.
  // Transport ready: claim a client slot (ServerCore::claim_slot) and queue the hello, or the
  // refusal that says which limit was reached.
  void begin();
  void on_write_done(const error_code& ec, size_t bytes);
  void on_stream_bytes(const uint8_t* data, size_t size);  // TCP: framing + parse
  void on_message(std::string_view bytes);                 // WebSocket: one whole message
  void on_read_error(const error_code& ec);
  // TCP: the client sent FIN. It may have only half-closed (`nc -N`, a script that writes its
  // subscribe and then just reads), so it keeps being served until a write fails or it resets;
  // a message cut off by the end of the input is refused. Nothing on the wire tells a half close
  // from a full one: a closed client is noticed at the next pose or status written to it.
  void on_input_ended();
  // A message longer than kMaxClientJsonBytes (WebSocket: seen before it is all read): the
  // bad_message error, then close (WebSocket code 1009).
  void reject_oversized();
  // The connection was a plain HTTP request (the viewer's files), not a client: logged quietly.
  void mark_http() { http_request_ = true; }
  bool discarding_input() const { return state_ != State::kOpen; }
  bool finished() const { return state_ == State::kClosed; }

  ServerCore& core_;
  std::shared_ptr<spdlog::logger> log_;

 private:
  enum class State { kStarting, kOpen, kClosing, kClosed };
  struct Queued {
    OutgoingPtr message;
    MessageType type;
  };

  void handle(const ClientMessage& message);
  // Bad input: error message, then close.
  void reject(const std::string& why, CloseKind kind = CloseKind::kBadMessage);
  void leave_open();
  void close_after_queue(CloseKind kind);
  void drop_queued_poses();
  void write_next();
  void set_frames(bool on);  // preview frames: WebSocket clients only

  Peer peer_;
  Transport transport_;
  Format format_;
  bool holds_slot_ = false;  // counted against max_clients
  bool announced_ = false;   // counted in client_count()
  State state_ = State::kStarting;
  std::optional<CloseKind> close_when_empty_;
  bool transport_closing_ = false;  // close_transport() was called
  bool writing_ = false;
  int64_t progress_ns_ = 0;   // last sign of the client taking bytes (while writing_)
  uint64_t bytes_acked_ = 0;  // TCP_INFO's count when last looked at (0: not yet)
  bool status_enabled_ = true;
  bool frames_enabled_ = false;  // counted in ServerCore::frame_viewers
  bool http_request_ = false;
  float max_rate_hz_ = 0.0f;
  std::optional<int64_t> last_pose_ns_;
  std::deque<Queued> queue_;
  OutgoingPtr in_flight_;
  MessageType in_flight_type_ = MessageType::kPose;
  size_t queued_poses_ = 0;
  std::vector<uint8_t> pending_input_;
  ClientStats stats_;
};

// Creates the WebSocket session (websocket_session.cpp keeps Beast out of the other files).
std::shared_ptr<Session> make_websocket_session(ServerCore& core, tcp::socket socket, Peer peer);
std::shared_ptr<Session> make_tcp_session(ServerCore& core, tcp::socket socket, Peer peer,
                                          Transport transport);

// Client slots in use, as the admission rules count them (io thread).
struct SlotCounts {
  uint32_t total = 0;
  std::array<uint32_t, 3> per_transport{};
  std::map<std::string, uint32_t> per_address;
};
// Which limit keeps a client from a slot, and the text it is told.
struct SlotRefusal {
  enum class Limit { kNone, kTotal, kAddress, kPort };
  Limit limit = Limit::kNone;
  std::string message;
  bool refused() const { return limit != Limit::kNone; }
};
// Why a client on `transport` from `address_key` may not have a slot now (kNone: it may): the
// total (max_clients), one host's share (max_clients_per_address), or the slots the other
// enabled ports keep for themselves (reserved_clients_per_port). Pure.
SlotRefusal slot_refusal(const PublishConfig& config, const SlotCounts& counts, Transport transport,
                         const std::string& address_key);

class ServerCore {
 public:
  ServerCore(PublishConfig config, HelloMessage hello);
  ~ServerCore();

  void start();
  void stop();
  void publish(std::shared_ptr<const PoseFrame> pose);                             // any thread
  void publish_status(const PipelineStatus& status);                               // any thread
  bool wants_preview(int64_t capture_ns);                                          // any thread
  void publish_preview(std::shared_ptr<const PreviewFrame> preview);               // any thread
  uint32_t frame_viewers() const { return frame_viewers_.load(); }                 // any thread
  ServerStats stats();                                                             // any thread
  uint32_t client_count() const { return clients_.load(); }                        // any thread
  bool wait_for_clients(uint32_t count, std::chrono::milliseconds timeout) const;  // any thread
  bool wait_for_clients_at_most(uint32_t count, std::chrono::milliseconds timeout) const;

  // For sessions (io thread).
  const PublishConfig& config() const { return config_; }
  const OutgoingPtr& hello() const { return hello_; }
  asio::io_context& io() { return io_; }
  const std::shared_ptr<spdlog::logger>& log() const { return log_; }
  // Whether a line of this kind may go to the log now; `suffix` says how many were held back.
  bool log_allowed(LogKind kind, std::string& suffix);
  void session_closed(Session* session);
  void count_bad_client() { ++bad_clients_; }
  void count_handshake_timeout() { ++handshake_timeouts_; }
  void count_stalled() { ++stalled_; }
  // A slot for `session`, or why not (then nothing is claimed). When the limit that stands in
  // the way is held by a client stalled for kEvictStalledAfter, that client is cut off and its
  // slot given to this one.
  std::string claim_slot(Session& session);
  void client_announced();                                   // a counted session queued its hello
  void client_left(const Session& session, bool announced);  // it stopped receiving poses
  // A pending request (the WebSocket port before its upgrade, or an HTTP reply) is done with.
  void request_done(Session* session);
  void frame_viewer_changed(bool added) { added ? ++frame_viewers_ : --frame_viewers_; }

  uint16_t port(Transport transport) const { return ports_[static_cast<size_t>(transport)]; }

 private:
  struct Listener {
    Listener(asio::io_context& io, Transport t) : transport(t), acceptor(io), retry(io) {}
    Transport transport;
    tcp::acceptor acceptor;
    asio::steady_timer retry;  // after an accept error such as EMFILE
  };

  void listen(Transport transport, int port);
  void accept_next(Listener& listener);
  void on_accept(Listener& listener, const error_code& ec, tcp::socket socket);
  // Runs `store` under the hand-off mutex (unless stopping) and posts one drain_handoff().
  template <typename Store>
  void hand_off(Store&& store);
  void drain_handoff();
  void begin_stop();
  void maybe_finish_stop();
  ServerStats collect_stats() const;
  void fill_counters(ServerStats& s) const;
  // Room for a new request from `address_key`: the oldest pending request of that address, or
  // of all, is cut off when its share or the total is full.
  void make_room_for_request(const std::string& address_key);
  void cut_request(Session* session);
  // Every sweep_period: cut off clients whose writes waited write_timeout_ms.
  void sweep_stalled();
  void arm_sweep();

  PublishConfig config_;
  OutgoingPtr hello_;
  std::shared_ptr<spdlog::logger> log_;
  asio::io_context io_;
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work_;
  std::thread thread_;
  std::vector<std::unique_ptr<Listener>> listeners_;
  std::map<Session*, std::shared_ptr<Session>> sessions_;  // io thread
  SlotCounts slots_;                                       // io thread
  // Pending requests in arrival order (the front is the oldest), and their count per address.
  std::list<Session*> pending_;                                   // io thread
  std::map<Session*, std::list<Session*>::iterator> pending_at_;  // io thread
  std::map<std::string, uint32_t> pending_per_address_;           // io thread
  asio::steady_timer sweep_timer_;
  bool sweep_armed_ = false;
  std::array<log::Limiter, static_cast<size_t>(LogKind::kCount)> log_limiters_;
  asio::steady_timer drain_timer_;
  bool stopping_ = false;  // io thread
  uint16_t ports_[3] = {0, 0, 0};
  std::atomic<bool> started_{false};
  std::atomic<bool> stopped_{false};

  // Hand-off from publish()/publish_status() (any thread) to the io thread.
  std::mutex handoff_mutex_;
  std::vector<std::shared_ptr<const PoseFrame>> handoff_poses_;
  std::vector<std::shared_ptr<const PoseFrame>> draining_poses_;  // io thread
  std::optional<PipelineStatus> handoff_status_;
  std::shared_ptr<const PreviewFrame> handoff_preview_;  // only the newest is kept
  bool drain_posted_ = false;
  bool accepting_handoff_ = false;
  size_t handoff_capacity_ = 64;

  std::atomic<uint32_t> clients_{0};
  mutable std::mutex clients_mutex_;
  mutable std::condition_variable clients_changed_;
  std::atomic<uint64_t> accepted_{0};
  std::atomic<uint64_t> refused_{0};
  std::atomic<uint64_t> bad_clients_{0};
  std::atomic<uint64_t> refused_address_{0};
  std::atomic<uint64_t> refused_port_{0};
  std::atomic<uint64_t> stalled_{0};
  std::atomic<uint64_t> evicted_{0};
  std::atomic<uint64_t> requests_cut_{0};
  std::atomic<uint64_t> handshake_timeouts_{0};
  std::atomic<uint64_t> log_lines_suppressed_{0};
  std::atomic<uint64_t> poses_published_{0};
  std::atomic<uint64_t> handoff_drops_{0};
  std::atomic<uint32_t> frame_viewers_{0};
  // Capture time of the last frame wants_preview() asked for (the rate limit over all viewers).
  std::atomic<int64_t> last_preview_ns_{std::numeric_limits<int64_t>::min()};
};

}  // namespace ego3dpose::publish
