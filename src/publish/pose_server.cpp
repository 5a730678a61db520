// PoseServer: the listeners, the hand-off from the inference thread, the per-client queue policy
// (Session) and the TCP transport. The WebSocket transport is in websocket_session.cpp.

#include <algorithm>
#include <array>
#include <chrono>
#include <future>
#include <stdexcept>

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <fmt/format.h>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/threads.hpp>
#include <ego3dpose/publish/pose_server.hpp>

#include "session.hpp"
#include "socket_info.hpp"

namespace ego3dpose::publish {

namespace {

// A refused or misbehaving client gets this long to read our error message and close.
constexpr auto kLingerTimeout = std::chrono::milliseconds(1000);
// Beyond this many sockets (refused ones still lingering included) over max_clients and
// max_pending_requests, new connections are closed without a message, so a connection flood
// cannot grow memory.
constexpr size_t kMaxSocketsOverLimit = 64;
constexpr auto kAcceptRetry = std::chrono::milliseconds(100);
constexpr size_t kReadChunkBytes = 4096;
// A client whose write has waited this long is not reading now: when the slot it holds is the
// one a new client needs, the new client gets it (write_timeout_ms would end it soon anyway).
constexpr int64_t kEvictStalledAfterNs = 500'000'000;
// How often writes are checked against write_timeout_ms.
constexpr auto kSweepPeriod = std::chrono::milliseconds(100);
// Lines of one LogKind per interval before the rest are counted instead.
constexpr int64_t kLogIntervalNs = 10'000'000'000;
constexpr uint32_t kLogBurst = 5;

Peer peer_of(const tcp::socket& socket) {
  error_code ec;
  const tcp::endpoint remote = socket.remote_endpoint(ec);
  if (ec) return {"unknown peer", "unknown"};
  asio::ip::address address = remote.address();
  if (address.is_v6() && address.to_v6().is_v4_mapped()) {
    address = asio::ip::make_address_v4(asio::ip::v4_mapped, address.to_v6());
  }
  if (address.is_v4()) {
    return {fmt::format("{}:{}", address.to_string(), remote.port()), address.to_string()};
  }
  // One IPv6 host commonly holds a whole /64: it is counted as one.
  asio::ip::address_v6::bytes_type bytes = address.to_v6().to_bytes();
  std::fill(bytes.begin() + 8, bytes.end(), 0);
  const std::string key =
      address.is_loopback() ? address.to_string() : asio::ip::address_v6(bytes).to_string() + "/64";
  return {fmt::format("[{}]:{}", address.to_string(), remote.port()), key};
}

// This machine's own processes: not held to max_clients_per_address (PublishConfig).
bool is_own_host(const std::string& address_key) {
  return address_key == "127.0.0.1" || address_key == "::1";
}

// Plain TCP: binary frames or JSON lines, depending on the session's format.
class TcpSession final : public Session {
 public:
  TcpSession(ServerCore& core, tcp::socket socket, Peer peer, Transport transport)
      : Session(core, std::move(peer), transport,
                transport == Transport::kTcp ? Format::kBinary : Format::kJson),
        socket_(std::move(socket)),
        linger_(core.io()) {}

  void start() override {
    begin();
    read();
  }

 private:
  void read() {
    socket_.async_read_some(asio::buffer(buffer_),
                            [self = shared_this()](const error_code& ec, size_t n) {
                              if (self->finished()) return;
                              if (ec == asio::error::eof) {
                                self->on_input_ended();
                                if (self->open()) self->watch_for_reset();
                                return;
                              }
                              if (ec) {
                                self->on_read_error(ec);
                                return;
                              }
                              self->on_stream_bytes(self->buffer_.data(), n);
                              if (!self->finished()) self->read();
                            });
  }

  // After the client's FIN: a client that has closed altogether answers our next write with a
  // reset, which ends the session at once instead of at the write after it.
  void watch_for_reset() {
    socket_.async_wait(tcp::socket::wait_error, [self = shared_this()](const error_code& ec) {
      if (!ec && !self->finished()) self->finish("disconnected (connection reset)");
    });
  }

  void write_message(std::string_view bytes, bool /*binary*/) override {
    asio::async_write(
        socket_, asio::buffer(bytes.data(), bytes.size()),
        [self = shared_this()](const error_code& ec, size_t n) { self->on_write_done(ec, n); });
  }

  void close_transport(CloseKind kind) override {
    error_code ec;
    socket_.shutdown(tcp::socket::shutdown_send, ec);
    if (kind == CloseKind::kShutdown) {
      finish("server stopping");
      return;
    }
    // Keep reading (and discarding) until the client closes, so our error message is not lost
    // to a reset caused by unread input; give up after the linger timeout.
    linger_.expires_after(kLingerTimeout);
    linger_.async_wait([self = shared_this()](const error_code& wait_ec) {
      if (!wait_ec) self->finish("closed after linger timeout");
    });
  }

  void abort_transport() override {
    linger_.cancel();
    error_code ec;
    socket_.close(ec);
  }

  int native_socket() override { return socket_.native_handle(); }

  std::shared_ptr<TcpSession> shared_this() {
    return std::static_pointer_cast<TcpSession>(shared_from_this());
  }

  tcp::socket socket_;
  asio::steady_timer linger_;
  std::array<uint8_t, kReadChunkBytes> buffer_{};
};

}  // namespace

bool too_soon_for_rate(int64_t since_ns, float rate_hz) {
  // 5% slack so a stream at exactly the requested rate passes despite timestamp jitter; a
  // timestamp that goes back (a replay that loops) restarts the count.
  const double min_gap_ns = 0.95e9 / static_cast<double>(rate_hz);
  return since_ns >= 0 && static_cast<double>(since_ns) < min_gap_ns;
}

const char* transport_name(Transport transport) {
  switch (transport) {
    case Transport::kTcp:
      return "tcp";
    case Transport::kJsonLines:
      return "json-lines";
    case Transport::kWebSocket:
      return "websocket";
  }
  return "?";
}

OutgoingPtr make_outgoing(const ServerMessage& message, bool binary, bool json) {
  auto out = std::make_shared<Outgoing>();
  out->type = message_type(message);
  if (binary) out->binary = encode_binary(message);
  if (json) out->json = encode_json(message);
  if (const auto* pose = std::get_if<PoseFrame>(&message)) {
    out->time_ns = pose->times.capture_ns != 0 ? pose->times.capture_ns : pose->times.published_ns;
  }
  return out;
}

std::shared_ptr<Session> make_tcp_session(ServerCore& core, tcp::socket socket, Peer peer,
                                          Transport transport) {
  return std::make_shared<TcpSession>(core, std::move(socket), std::move(peer), transport);
}

SlotRefusal slot_refusal(const PublishConfig& config, const SlotCounts& counts, Transport transport,
                         const std::string& address_key) {
  using Limit = SlotRefusal::Limit;
  const auto max_clients = static_cast<uint32_t>(std::max(config.max_clients, 0));
  if (counts.total >= max_clients) {
    return {Limit::kTotal,
            fmt::format("client limit of {} reached; try again later", config.max_clients)};
  }
  if (config.max_clients_per_address > 0 && !is_own_host(address_key)) {
    const auto it = counts.per_address.find(address_key);
    const uint32_t used = it == counts.per_address.end() ? 0 : it->second;
    if (used >= static_cast<uint32_t>(config.max_clients_per_address)) {
      return {Limit::kAddress,
              fmt::format("client limit of {} per address reached for {}; try again later",
                          config.max_clients_per_address, address_key)};
    }
  }
  // Slots the other enabled ports keep and have not filled; at most max_clients / ports each, so
  // a small max_clients still serves every port.
  const bool enabled[3] = {config.tcp_enabled, config.json_enabled, config.websocket_enabled};
  const uint32_t ports = static_cast<uint32_t>(enabled[0]) + enabled[1] + enabled[2];
  const uint32_t reserve =
      std::min(static_cast<uint32_t>(std::max(config.reserved_clients_per_port, 0)),
               ports > 0 ? max_clients / ports : 0);
  uint32_t kept_by_others = 0;
  for (size_t t = 0; t < 3; ++t) {
    if (t == static_cast<size_t>(transport) || !enabled[t]) continue;
    kept_by_others += reserve - std::min(reserve, counts.per_transport[t]);
  }
  if (max_clients - counts.total <= kept_by_others) {
    return {Limit::kPort,
            fmt::format("client limit of {} reached for {} clients (the other ports keep {} "
                        "slots); try again later",
                        max_clients - kept_by_others, transport_name(transport), kept_by_others)};
  }
  return {};
}

std::map<std::string, uint64_t> connection_counters(const ServerStats& stats) {
  return {{"accepted", stats.accepted},
          {"refused", stats.refused},
          {"refused_address", stats.refused_address},
          {"refused_port", stats.refused_port},
          {"bad", stats.bad_clients},
          {"stalled", stats.stalled},
          {"evicted", stats.evicted},
          {"requests_cut", stats.requests_cut},
          {"handshake_timeouts", stats.handshake_timeouts},
          {"log_lines_suppressed", stats.log_lines_suppressed}};
}

// ---- Session: the per-client queue policy
// ----------------------------------------------------------

Session::Session(ServerCore& core, Peer peer, Transport transport, Format format)
    : core_(core),
      log_(core.log()),
      peer_(std::move(peer)),
      transport_(transport),
      format_(format) {
  stats_.peer = peer_.text;
  stats_.transport = transport_;
  stats_.format = format_;
}

ClientStats Session::stats() const {
  ClientStats s = stats_;
  s.format = format_;
  s.queued = queue_.size();
  return s;
}

int64_t Session::stalled_ns(int64_t now_ns) {
  if (!writing_ || state_ == State::kClosed) return 0;
  if (const std::optional<uint64_t> acked = bytes_acked(native_socket());
      acked && *acked != bytes_acked_) {
    // A big message (a preview frame) still on its way: progress (the first look only learns
    // where the count stands).
    if (bytes_acked_ != 0) progress_ns_ = now_ns;
    bytes_acked_ = *acked;
  }
  return std::max<int64_t>(0, now_ns - progress_ns_);
}

void Session::cut_off_stalled(int64_t stalled_for_ns, const char* why) {
  std::string suffix;
  if (core_.log_allowed(LogKind::kStalled, suffix)) {
    log_->warn("client {} ({}) took no bytes for {:.1f} s, cutting it off ({}){}", peer(),
               transport_name(transport_), static_cast<double>(stalled_for_ns) * 1e-9, why, suffix);
  }
  discard_unsent_on_close(native_socket());
  finish(fmt::format("cut off: not reading ({})", why));
}

void Session::begin() {
  if (state_ != State::kStarting) return;
  const std::string why = core_.claim_slot(*this);
  if (why.empty()) {
    holds_slot_ = true;
    state_ = State::kOpen;
    announced_ = true;
    queue_.push_back({core_.hello(), MessageType::kHello});
    core_.client_announced();
    write_next();
    return;
  }
  state_ = State::kClosing;
  queue_.push_back(
      {make_outgoing(ErrorMessage{ErrorCode::kClientLimit, why}, true, true), MessageType::kError});
  close_after_queue(CloseKind::kRefused);
}

void Session::deliver(const OutgoingPtr& message) {
  if (state_ != State::kOpen) return;
  if (message->type == MessageType::kStatus || message->type == MessageType::kFrame) {
    if (message->type == MessageType::kStatus && !status_enabled_) return;
    // Preview frames exist only in JSON, for viewers that asked for them.
    if (message->type == MessageType::kFrame && (!frames_enabled_ || format_ != Format::kJson))
      return;
    for (Queued& queued : queue_) {
      if (queued.type == message->type) {
        queued.message = message;  // coalesced: the newest replaces the unsent one
        return;
      }
    }
    queue_.push_back({message, message->type});
    write_next();
    return;
  }
  if (max_rate_hz_ > 0.0f && last_pose_ns_ &&
      too_soon_for_rate(message->time_ns - *last_pose_ns_, max_rate_hz_)) {
    ++stats_.poses_rate_limited;
    return;
  }
  last_pose_ns_ = message->time_ns;
  if (queued_poses_ >= static_cast<size_t>(core_.config().queue_depth)) {
    const auto oldest = std::find_if(queue_.begin(), queue_.end(),
                                     [](const Queued& q) { return q.type == MessageType::kPose; });
    if (oldest != queue_.end()) {
      queue_.erase(oldest);
      --queued_poses_;
      ++stats_.poses_dropped;
    }
  }
  queue_.push_back({message, MessageType::kPose});
  ++queued_poses_;
  write_next();
}

void Session::write_next() {
  while (!writing_ && state_ != State::kClosed && state_ != State::kStarting) {
    if (queue_.empty()) {
      if (close_when_empty_ && !transport_closing_) {
        // Once only: a second WebSocket async_close would wait forever behind the first.
        transport_closing_ = true;
        close_transport(*close_when_empty_);
      }
      return;
    }
    Queued next = std::move(queue_.front());
    queue_.pop_front();
    if (next.type == MessageType::kPose) --queued_poses_;
    const std::string& bytes = next.message->bytes(format_);
    if (bytes.empty()) {
      // Defensive: poses and status carry both encodings (drain_handoff), so this is not
      // expected; a message without this client's encoding is skipped, never sent empty.
      if (next.type == MessageType::kPose) ++stats_.poses_dropped;
      continue;
    }
    in_flight_ = std::move(next.message);
    in_flight_type_ = next.type;
    writing_ = true;
    progress_ns_ = monotonic_now_ns();
    write_message(bytes, format_ == Format::kBinary);
  }
}

void Session::on_write_done(const error_code& ec, size_t bytes) {
  writing_ = false;
  if (state_ == State::kClosed) return;
  if (ec) {
    finish("write failed: " + ec.message());
    return;
  }
  stats_.bytes_sent += bytes;
  if (in_flight_type_ == MessageType::kPose) ++stats_.poses_sent;
  in_flight_.reset();
  write_next();
}

void Session::on_stream_bytes(const uint8_t* data, size_t size) {
  if (discarding_input()) return;
  pending_input_.insert(pending_input_.end(), data, data + size);
  size_t offset = 0;
  while (state_ == State::kOpen && offset < pending_input_.size()) {
    const Scan<ClientMessage> scan =
        scan_client_stream(pending_input_.data() + offset, pending_input_.size() - offset);
    if (scan.status == ScanStatus::kNeedMore) break;
    if (scan.status == ScanStatus::kError) {
      reject(scan.error);
      return;
    }
    offset += scan.consumed;
    if (scan.status == ScanStatus::kIgnored) {
      log_->debug("client {} ({}): ignored a message of an unknown type", peer(),
                  transport_name(transport_));
    } else if (scan.status == ScanStatus::kMessage) {
      handle(*scan.message);
    }
  }
  if (state_ == State::kOpen) {
    pending_input_.erase(pending_input_.begin(),
                         pending_input_.begin() + static_cast<std::ptrdiff_t>(offset));
  } else {
    pending_input_.clear();
  }
}

void Session::on_message(std::string_view bytes) {
  if (discarding_input()) return;
  const Scan<ClientMessage> scan = parse_client_message(bytes);
  if (scan.status == ScanStatus::kError) {
    reject(scan.error);
  } else if (scan.status == ScanStatus::kMessage) {
    handle(*scan.message);
  } else {
    log_->debug("client {} ({}): ignored a message of an unknown type", peer(),
                transport_name(transport_));
  }
}

void Session::on_input_ended() {
  if (state_ != State::kOpen) {
    finish("closed");  // a refused or rejected client closing after our error message
    return;
  }
  if (!pending_input_.empty()) {
    reject("message cut off by the end of the input");
    return;
  }
  log_->debug("client {} ({}) closed its sending side; serving it until it closes", peer(),
              transport_name(transport_));
}

void Session::on_read_error(const error_code& ec) {
  if (state_ == State::kClosed) return;
  if (state_ == State::kOpen) {
    finish("disconnected (" + ec.message() + ")");
  } else {
    finish("closed (" + ec.message() + ")");
  }
}

void Session::handle(const ClientMessage& message) {
  ++stats_.messages_received;
  if (const auto* ping = std::get_if<PingMessage>(&message)) {
    auto pong = make_outgoing(PongMessage{ping->token, monotonic_now_ns()}, true, true);
    for (Queued& queued : queue_) {
      if (queued.type == MessageType::kPong) {
        queued.message = std::move(pong);  // a client that pings faster than it reads
        return;
      }
    }
    queue_.push_back({std::move(pong), MessageType::kPong});
    write_next();
    return;
  }
  const auto& subscribe = std::get<SubscribeMessage>(message);
  if (subscribe.max_rate_hz) {
    max_rate_hz_ = *subscribe.max_rate_hz;
    last_pose_ns_.reset();
  }
  if (subscribe.status) {
    status_enabled_ = *subscribe.status;
    if (!status_enabled_) {
      queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                                  [](const Queued& q) { return q.type == MessageType::kStatus; }),
                   queue_.end());
    }
  }
  if (subscribe.frames) set_frames(*subscribe.frames);
  if (subscribe.format && *subscribe.format != format_) {
    format_ = *subscribe.format;
    // The hello in the new encoding marks the switch; it goes before anything still queued.
    // Messages are encoded at write time, so one unsent hello serves any number of switches
    // (a client that flips formats without reading must not grow the queue).
    const bool hello_queued = std::any_of(queue_.begin(), queue_.end(), [](const Queued& q) {
      return q.type == MessageType::kHello;
    });
    if (!hello_queued) queue_.push_front({core_.hello(), MessageType::kHello});
  }
  log_->debug("client {} ({}): subscribe format={} max_rate_hz={} status={} frames={}", peer(),
              transport_name(transport_), format_name(format_), max_rate_hz_, status_enabled_,
              frames_enabled_);
  write_next();
}

void Session::set_frames(bool on) {
  if (transport_ != Transport::kWebSocket) {
    if (on)
      log_->debug("client {} ({}): preview frames are for WebSocket clients only", peer(),
                  transport_name(transport_));
    return;
  }
  if (on == frames_enabled_) return;
  frames_enabled_ = on;
  core_.frame_viewer_changed(on);
  if (!on) {
    queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                                [](const Queued& q) { return q.type == MessageType::kFrame; }),
                 queue_.end());
  }
}

void Session::drop_queued_poses() {
  queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                              [](const Queued& q) {
                                return q.type == MessageType::kPose ||
                                       q.type == MessageType::kStatus ||
                                       q.type == MessageType::kFrame;
                              }),
               queue_.end());
  queued_poses_ = 0;
}

void Session::reject_oversized() {
  reject(fmt::format("message longer than {} bytes", kMaxClientJsonBytes), CloseKind::kTooBig);
}

void Session::reject(const std::string& why, CloseKind kind) {
  std::string suffix;
  if (core_.log_allowed(LogKind::kBadMessage, suffix)) {
    log_->warn("client {} ({}) sent a bad message, disconnecting it: {}{}", peer(),
               transport_name(transport_), why, suffix);
  }
  core_.count_bad_client();
  leave_open();
  state_ = State::kClosing;
  drop_queued_poses();
  queue_.push_back(
      {make_outgoing(ErrorMessage{ErrorCode::kBadMessage, why}, true, true), MessageType::kError});
  close_after_queue(kind);
}

void Session::drain_and_close() {
  if (state_ == State::kClosed) return;
  if (state_ == State::kStarting) {
    finish("server stopping");
    return;
  }
  if (state_ == State::kClosing) return;  // already closing (refused, bad input): let it finish
  leave_open();
  state_ = State::kClosing;
  queue_.push_back(
      {make_outgoing(ErrorMessage{ErrorCode::kShuttingDown, "server stopping"}, true, true),
       MessageType::kError});
  close_after_queue(CloseKind::kShutdown);
}

void Session::close_after_queue(CloseKind kind) {
  close_when_empty_ = kind;
  write_next();
}

void Session::leave_open() {
  set_frames(false);
  if (holds_slot_) {
    core_.client_left(*this, announced_);
    holds_slot_ = false;
    announced_ = false;
  }
}

void Session::finish(const std::string& reason) {
  if (state_ == State::kClosed) return;
  const auto self = shared_from_this();  // session_closed() may drop the last other owner
  const bool was_client = holds_slot_;
  leave_open();
  state_ = State::kClosed;
  abort_transport();
  std::string suffix;
  if ((was_client || stats_.poses_sent > 0) && !http_request_) {
    if (core_.log_allowed(LogKind::kLeft, suffix)) {
      log_->info("client {} ({}) {}; sent {} poses, dropped {}, rate-limited {}{}", peer(),
                 transport_name(transport_), reason, stats_.poses_sent, stats_.poses_dropped,
                 stats_.poses_rate_limited, suffix);
    }
  } else {
    log_->debug("client {} ({}) {}", peer(), transport_name(transport_), reason);
  }
  core_.session_closed(this);
}

// ---- ServerCore
// ----------------------------------------------------------------------------------

ServerCore::ServerCore(PublishConfig config, HelloMessage hello)
    : config_(std::move(config)),
      hello_(make_outgoing(hello, true, true)),
      log_(log::get("publish")),
      sweep_timer_(io_),
      drain_timer_(io_),
      handoff_capacity_(std::max<size_t>(64, static_cast<size_t>(config_.queue_depth))) {
  handoff_poses_.reserve(handoff_capacity_);
  draining_poses_.reserve(handoff_capacity_);
  log_limiters_.fill(log::Limiter(kLogIntervalNs, kLogBurst));
}

bool ServerCore::log_allowed(LogKind kind, std::string& suffix) {
  if (log::Limiter& limiter = log_limiters_[static_cast<size_t>(kind)];
      !limiter.allow(monotonic_now_ns(), suffix)) {
    ++log_lines_suppressed_;
    return false;
  }
  return true;
}

ServerCore::~ServerCore() {
  stop();
}

void ServerCore::listen(Transport transport, int requested_port) {
  error_code ec;
  const asio::ip::address address = asio::ip::make_address(config_.bind_address, ec);
  if (ec) {
    throw std::runtime_error(
        fmt::format("publish: bad bind_address '{}': {}", config_.bind_address, ec.message()));
  }
  auto listener = std::make_unique<Listener>(io_, transport);
  const tcp::endpoint endpoint(address, static_cast<uint16_t>(requested_port));
  const auto fail = [&](const char* step) {
    throw std::runtime_error(fmt::format("publish: cannot listen for {} clients on {}:{} ({}): {}",
                                         transport_name(transport), config_.bind_address,
                                         requested_port, step, ec.message()));
  };
  listener->acceptor.open(endpoint.protocol(), ec);
  if (ec) fail("socket");
  listener->acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (ec) fail("SO_REUSEADDR");
  listener->acceptor.bind(endpoint, ec);
  if (ec) fail("bind");
  listener->acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) fail("listen");
  ports_[static_cast<size_t>(transport)] = listener->acceptor.local_endpoint(ec).port();
  log_->info("serving {} clients on {}:{}", transport_name(transport), config_.bind_address,
             port(transport));
  listeners_.push_back(std::move(listener));
}

void ServerCore::start() {
  if (started_) throw std::logic_error("PoseServer::start called twice");
  if (config_.tcp_enabled) listen(Transport::kTcp, config_.tcp_port);
  if (config_.json_enabled) listen(Transport::kJsonLines, config_.json_port);
  if (config_.websocket_enabled) listen(Transport::kWebSocket, config_.websocket_port);
  for (auto& listener : listeners_)
    accept_next(*listener);
  {
    std::lock_guard<std::mutex> lock(handoff_mutex_);
    accepting_handoff_ = true;
  }
  work_.emplace(asio::make_work_guard(io_));
  thread_ = std::thread([this] {
    set_thread_name("e3p-server");
    for (;;) {
      try {
        io_.run();
        return;
      } catch (const std::exception& e) {
        // A handler that throws is a bug; log it and keep serving the other clients.
        log_->error("io thread: unexpected exception: {}", e.what());
      }
    }
  });
  started_ = true;
}

void ServerCore::stop() {
  if (!started_ || stopped_.exchange(true)) return;
  asio::post(io_, [this] { begin_stop(); });
  work_.reset();
  thread_.join();
  log_->info("publisher stopped: {} clients served, {} refused, {} dropped for bad input",
             accepted_.load(), refused_.load(), bad_clients_.load());
}

void ServerCore::accept_next(Listener& listener) {
  listener.acceptor.async_accept([this, &listener](const error_code& ec, tcp::socket socket) {
    on_accept(listener, ec, std::move(socket));
  });
}

void ServerCore::on_accept(Listener& listener, const error_code& ec, tcp::socket socket) {
  if (stopping_ || ec == asio::error::operation_aborted) return;
  if (ec) {
    // E.g. EMFILE: retry shortly instead of spinning on the same error.
    std::string suffix;
    if (log_allowed(LogKind::kAcceptFailed, suffix)) {
      log_->warn("accept on port {} failed: {}{}", port(listener.transport), ec.message(), suffix);
    }
    listener.retry.expires_after(kAcceptRetry);
    listener.retry.async_wait([this, &listener](const error_code& wait_ec) {
      if (!wait_ec && !stopping_) accept_next(listener);
    });
    return;
  }
  Peer peer = peer_of(socket);
  const bool websocket = listener.transport == Transport::kWebSocket;
  if (websocket) make_room_for_request(peer.address_key);
  if (sessions_.size() >= static_cast<size_t>(config_.max_clients) +
                              static_cast<size_t>(config_.max_pending_requests) +
                              kMaxSocketsOverLimit) {
    ++refused_;
    log_->debug("closing connection from {} at once: too many sockets", peer.text);
    error_code close_ec;
    socket.close(close_ec);
    accept_next(listener);
    return;
  }
  error_code opt_ec;
  socket.set_option(tcp::no_delay(true), opt_ec);
  if (config_.send_buffer_bytes > 0) {
    socket.set_option(asio::socket_base::send_buffer_size(config_.send_buffer_bytes), opt_ec);
  }
  const std::string address_key = peer.address_key;
  std::shared_ptr<Session> session =
      websocket ? make_websocket_session(*this, std::move(socket), std::move(peer))
                : make_tcp_session(*this, std::move(socket), std::move(peer), listener.transport);
  sessions_.emplace(session.get(), session);
  if (websocket) {
    // Until its request is complete it is pending: no client slot, one of max_pending_requests.
    pending_at_[session.get()] = pending_.insert(pending_.end(), session.get());
    ++pending_per_address_[address_key];
  }
  arm_sweep();
  session->start();
  accept_next(listener);
}

void ServerCore::make_room_for_request(const std::string& address_key) {
  const auto per_address =
      static_cast<uint32_t>(std::max(config_.max_pending_requests_per_address, 1));
  const auto it = pending_per_address_.find(address_key);
  if (it != pending_per_address_.end() && it->second >= per_address) {
    for (Session* oldest : pending_) {
      if (oldest->address_key() == address_key) {
        cut_request(oldest);
        break;
      }
    }
  }
  if (pending_.size() >= static_cast<size_t>(std::max(config_.max_pending_requests, 1))) {
    cut_request(pending_.front());
  }
}

void ServerCore::cut_request(Session* session) {
  ++requests_cut_;
  std::string suffix;
  if (log_allowed(LogKind::kRequestCut, suffix)) {
    log_->warn(
        "cutting off the oldest pending request, from {}, to make room for a newer one "
        "(publish.max_pending_requests, max_pending_requests_per_address){}",
        session->peer(), suffix);
  }
  request_done(session);
  session->finish("request cut off to make room for newer ones");
}

void ServerCore::request_done(Session* session) {
  const auto it = pending_at_.find(session);
  if (it == pending_at_.end()) return;
  pending_.erase(it->second);
  pending_at_.erase(it);
  const auto count = pending_per_address_.find(session->address_key());
  if (count != pending_per_address_.end() && --count->second == 0)
    pending_per_address_.erase(count);
}

std::string ServerCore::claim_slot(Session& session) {
  const Transport transport = session.transport();
  const std::string& address = session.address_key();
  SlotRefusal why = slot_refusal(config_, slots_, transport, address);
  // A limit held by a client that is not reading: the newcomer takes that client's slot.
  for (int attempt = 0; why.refused() && attempt < 3; ++attempt) {
    const int64_t now = monotonic_now_ns();
    Session* victim = nullptr;
    int64_t longest = kEvictStalledAfterNs - 1;
    for (const auto& [raw, other] : sessions_) {
      if (!other->holds_slot() || raw == &session) continue;
      const int64_t stalled = other->stalled_ns(now);
      if (stalled <= longest) continue;
      SlotCounts without = slots_;  // would its slot be one this newcomer may have?
      --without.total;
      --without.per_transport[static_cast<size_t>(other->transport())];
      --without.per_address[other->address_key()];
      if (slot_refusal(config_, without, transport, address).refused()) continue;
      victim = raw;
      longest = stalled;
    }
    if (victim == nullptr) break;
    ++evicted_;
    ++stalled_;
    victim->cut_off_stalled(longest, "its slot was needed by a new client");
    why = slot_refusal(config_, slots_, transport, address);
  }
  std::string suffix;
  if (why.refused()) {
    ++refused_;
    if (why.limit == SlotRefusal::Limit::kAddress) ++refused_address_;
    if (why.limit == SlotRefusal::Limit::kPort) ++refused_port_;
    if (log_allowed(LogKind::kRefused, suffix)) {
      log_->warn("refusing client {} ({}): {}{}", session.peer(), transport_name(transport),
                 why.message, suffix);
    }
    return why.message;
  }
  ++slots_.total;
  ++slots_.per_transport[static_cast<size_t>(transport)];
  ++slots_.per_address[address];
  ++accepted_;
  if (log_allowed(LogKind::kConnected, suffix)) {
    log_->info("client {} connected ({}), {} of {} client slots in use{}", session.peer(),
               transport_name(transport), slots_.total, config_.max_clients, suffix);
  }
  return {};
}

void ServerCore::arm_sweep() {
  if (sweep_armed_ || stopping_) return;
  sweep_armed_ = true;
  sweep_timer_.expires_after(kSweepPeriod);
  sweep_timer_.async_wait([this](const error_code& ec) {
    sweep_armed_ = false;
    if (ec || stopping_) return;
    sweep_stalled();
    if (!sessions_.empty()) arm_sweep();
  });
}

void ServerCore::sweep_stalled() {
  if (config_.write_timeout_ms <= 0) return;
  const int64_t limit_ns = static_cast<int64_t>(config_.write_timeout_ms) * 1'000'000;
  const int64_t now = monotonic_now_ns();
  std::vector<std::pair<std::shared_ptr<Session>, int64_t>> stalled;
  for (const auto& [raw, session] : sessions_) {
    if (const int64_t waited = session->stalled_ns(now); waited >= limit_ns)
      stalled.emplace_back(session, waited);
  }
  for (const auto& [session, waited] : stalled) {
    ++stalled_;
    session->cut_off_stalled(waited, "publish.write_timeout_ms");
  }
}

void ServerCore::client_announced() {
  {
    std::lock_guard<std::mutex> lock(clients_mutex_);
    ++clients_;
  }
  clients_changed_.notify_all();
}

void ServerCore::client_left(const Session& session, bool announced) {
  --slots_.total;
  --slots_.per_transport[static_cast<size_t>(session.transport())];
  if (const auto it = slots_.per_address.find(session.address_key());
      it != slots_.per_address.end() && --it->second == 0) {
    slots_.per_address.erase(it);
  }
  if (announced) {
    {
      std::lock_guard<std::mutex> lock(clients_mutex_);
      --clients_;
    }
    clients_changed_.notify_all();
  }
}

bool ServerCore::wait_for_clients(uint32_t count, std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(clients_mutex_);
  return clients_changed_.wait_for(lock, timeout, [&] { return clients_.load() >= count; });
}

bool ServerCore::wait_for_clients_at_most(uint32_t count, std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(clients_mutex_);
  return clients_changed_.wait_for(lock, timeout, [&] { return clients_.load() <= count; });
}

void ServerCore::session_closed(Session* session) {
  request_done(session);
  sessions_.erase(session);
  maybe_finish_stop();
}

template <typename Store>
void ServerCore::hand_off(Store&& store) {
  bool post = false;
  {
    std::lock_guard<std::mutex> lock(handoff_mutex_);
    if (!accepting_handoff_) return;
    store();
    post = !drain_posted_;  // one drain in flight takes everything handed off until it runs
    drain_posted_ = true;
  }
  if (post) asio::post(io_, [this] { drain_handoff(); });
}

void ServerCore::publish(std::shared_ptr<const PoseFrame> pose) {
  if (!pose) return;
  ++poses_published_;
  hand_off([&] {
    if (handoff_poses_.size() >= handoff_capacity_) {
      handoff_poses_.erase(handoff_poses_.begin());
      ++handoff_drops_;
    }
    handoff_poses_.push_back(std::move(pose));
  });
}

void ServerCore::publish_status(const PipelineStatus& status) {
  hand_off([&] { handoff_status_ = status; });
}

bool ServerCore::wants_preview(int64_t capture_ns) {
  if (config_.preview_rate_hz <= 0.0f || frame_viewers_.load() == 0) return false;
  const int64_t last = last_preview_ns_.load();
  if (last != std::numeric_limits<int64_t>::min() &&
      too_soon_for_rate(capture_ns - last, config_.preview_rate_hz)) {
    return false;
  }
  last_preview_ns_.store(capture_ns);
  return true;
}

void ServerCore::publish_preview(std::shared_ptr<const PreviewFrame> preview) {
  if (!preview) return;
  hand_off([&] { handoff_preview_ = std::move(preview); });
}

void ServerCore::drain_handoff() {
  std::optional<PipelineStatus> status;
  std::shared_ptr<const PreviewFrame> preview;
  {
    std::lock_guard<std::mutex> lock(handoff_mutex_);
    draining_poses_.swap(handoff_poses_);
    status.swap(handoff_status_);
    preview.swap(handoff_preview_);
    drain_posted_ = false;
  }
  // Both encodings are made whenever anyone listens (a few microseconds per pose), so a client
  // that switches format never finds a queued pose without its new encoding.
  bool anyone = false;
  for (const auto& [raw, session] : sessions_)
    anyone = anyone || session->open();
  if (!stopping_ && anyone) {
    for (const auto& pose : draining_poses_) {
      const OutgoingPtr message = make_outgoing(*pose, true, true);
      for (const auto& [raw, session] : sessions_)
        session->deliver(message);
    }
    if (status) {
      status->clients = clients_.load();
      ServerStats counters;
      fill_counters(counters);
      status->connections = connection_counters(counters);
      const OutgoingPtr message = make_outgoing(*status, true, true);
      for (const auto& [raw, session] : sessions_)
        session->deliver(message);
    }
    if (preview && frame_viewers_.load() > 0) {
      auto message = std::make_shared<Outgoing>();
      message->type = MessageType::kFrame;
      message->json = encode_preview_json(*preview);
      message->time_ns = preview->capture_ns;
      const OutgoingPtr shared = message;
      for (const auto& [raw, session] : sessions_)
        session->deliver(shared);
    }
  }
  draining_poses_.clear();
}

void ServerCore::begin_stop() {
  stopping_ = true;
  sweep_timer_.cancel();
  {
    std::lock_guard<std::mutex> lock(handoff_mutex_);
    accepting_handoff_ = false;
    handoff_poses_.clear();
    handoff_status_.reset();
    handoff_preview_.reset();
  }
  for (auto& listener : listeners_) {
    error_code ec;
    listener->acceptor.close(ec);
    listener->retry.cancel();
  }
  // Copy: a session may finish (and leave the map) inside drain_and_close().
  std::vector<std::shared_ptr<Session>> sessions;
  for (const auto& [raw, session] : sessions_)
    sessions.push_back(session);
  for (const auto& session : sessions)
    session->drain_and_close();
  if (sessions_.empty()) return;
  drain_timer_.expires_after(std::chrono::milliseconds(config_.drain_timeout_ms));
  drain_timer_.async_wait([this](const error_code& ec) {
    if (ec) return;
    std::vector<std::shared_ptr<Session>> left;
    for (const auto& [raw, session] : sessions_)
      left.push_back(session);
    for (const auto& session : left)
      session->finish("cut off: did not drain in time");
  });
}

void ServerCore::maybe_finish_stop() {
  if (stopping_ && sessions_.empty()) drain_timer_.cancel();
}

void ServerCore::fill_counters(ServerStats& s) const {
  s.clients = clients_.load();
  s.accepted = accepted_.load();
  s.refused = refused_.load();
  s.refused_address = refused_address_.load();
  s.refused_port = refused_port_.load();
  s.bad_clients = bad_clients_.load();
  s.stalled = stalled_.load();
  s.evicted = evicted_.load();
  s.requests_cut = requests_cut_.load();
  s.handshake_timeouts = handshake_timeouts_.load();
  s.log_lines_suppressed = log_lines_suppressed_.load();
  s.poses_published = poses_published_.load();
  s.handoff_drops = handoff_drops_.load();
}

ServerStats ServerCore::collect_stats() const {
  ServerStats s;
  fill_counters(s);
  s.pending_requests = static_cast<uint32_t>(pending_.size());
  for (const auto& [raw, session] : sessions_) {
    if (session->open()) s.per_client.push_back(session->stats());
  }
  return s;
}

ServerStats ServerCore::stats() {
  if (!started_ || stopped_) return collect_stats();
  auto promise = std::make_shared<std::promise<ServerStats>>();
  std::future<ServerStats> future = promise->get_future();
  asio::post(io_, [this, promise] { promise->set_value(collect_stats()); });
  if (future.wait_for(std::chrono::seconds(1)) == std::future_status::ready) return future.get();
  ServerStats s;  // the io thread is stuck: counters only
  fill_counters(s);
  return s;
}

// ---- PoseServer --------------------------------------------------------------------------------

PoseServer::PoseServer(PublishConfig config, HelloMessage hello)
    : core_(std::make_unique<ServerCore>(std::move(config), std::move(hello))) {}
PoseServer::~PoseServer() {
  stop();
}
void PoseServer::start() {
  core_->start();
}
void PoseServer::stop() {
  core_->stop();
}
void PoseServer::publish(std::shared_ptr<const PoseFrame> pose) {
  core_->publish(std::move(pose));
}
void PoseServer::publish_status(const PipelineStatus& status) {
  core_->publish_status(status);
}
bool PoseServer::wants_preview(int64_t capture_ns) {
  return core_->wants_preview(capture_ns);
}
void PoseServer::publish_preview(std::shared_ptr<const PreviewFrame> preview) {
  core_->publish_preview(std::move(preview));
}
uint32_t PoseServer::frame_viewers() const {
  return core_->frame_viewers();
}
uint16_t PoseServer::tcp_port() const {
  return core_->port(Transport::kTcp);
}
uint16_t PoseServer::json_port() const {
  return core_->port(Transport::kJsonLines);
}
uint16_t PoseServer::websocket_port() const {
  return core_->port(Transport::kWebSocket);
}
uint32_t PoseServer::client_count() const {
  return core_->client_count();
}
bool PoseServer::wait_for_clients(uint32_t count, std::chrono::milliseconds timeout) const {
  return core_->wait_for_clients(count, timeout);
}
bool PoseServer::wait_for_clients_at_most(uint32_t count, std::chrono::milliseconds timeout) const {
  return core_->wait_for_clients_at_most(count, timeout);
}
ServerStats PoseServer::stats() const {
  return core_->stats();
}
const PublishConfig& PoseServer::config() const {
  return core_->config();
}

}  // namespace ego3dpose::publish
