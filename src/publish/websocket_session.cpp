// The WebSocket transport (Boost.Beast): JSON text frames by default, binary frames after a
// subscribe to the binary format. Kept in its own file so only it compiles Beast.

#include <chrono>

#include <boost/beast/core.hpp>
#include <boost/beast/http/field.hpp>
#include <boost/beast/websocket.hpp>

#include "session.hpp"

namespace ego3dpose::publish {
namespace {

namespace beast = boost::beast;
namespace websocket = beast::websocket;

class WebSocketSession final : public Session {
 public:
  WebSocketSession(ServerCore& core, tcp::socket socket, std::string peer, bool counted)
      : Session(core, std::move(peer), Transport::kWebSocket, Format::kJson, counted),
        ws_(std::move(socket)) {}

  void start() override {
    const auto handshake = std::chrono::milliseconds(core_.config().handshake_timeout_ms);
    beast::get_lowest_layer(ws_).expires_after(handshake);
    ws_.read_message_max(kMaxClientJsonBytes);
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& response) {
      response.set(beast::http::field::server, "ego3dpose");
    }));
    ws_.async_accept([self = shared_this()](const error_code& ec) { self->on_handshake(ec); });
  }

 private:
  void on_handshake(const error_code& ec) {
    if (finished()) return;
    if (ec) {
      // Not a WebSocket upgrade (or too slow to send one): garbage as far as we are concerned.
      if (ec != beast::error::timeout && ec != asio::error::eof) {
        log_->warn("client {} (websocket): handshake failed, disconnecting it: {}", peer(),
                   ec.message());
        core_.count_bad_client();
      }
      finish("handshake failed (" + ec.message() + ")");
      return;
    }
    // From here Beast's own timeouts apply (the close handshake); a quiet client is fine.
    beast::get_lowest_layer(ws_).expires_never();
    websocket::stream_base::timeout timeouts{};
    timeouts.handshake_timeout = std::chrono::milliseconds(core_.config().handshake_timeout_ms);
    timeouts.idle_timeout = websocket::stream_base::none();
    timeouts.keep_alive_pings = false;
    ws_.set_option(timeouts);
    begin();
    read();
  }

  void read() {
    ws_.async_read(buffer_, [self = shared_this()](const error_code& ec, size_t) {
      if (self->finished()) return;
      if (ec) {
        if (ec == websocket::error::message_too_big) {
          self->log_->warn("client {} (websocket) sent a message over {} bytes, disconnecting it",
                           self->peer(), kMaxClientJsonBytes);
          self->core_.count_bad_client();
        }
        self->on_read_error(ec);
        return;
      }
      const auto data = self->buffer_.data();
      self->on_message(std::string_view(static_cast<const char*>(data.data()), data.size()));
      self->buffer_.consume(self->buffer_.size());
      if (!self->finished()) self->read();
    });
  }

  void write_message(std::string_view bytes, bool binary) override {
    if (!binary && !bytes.empty() && bytes.back() == '\n') bytes.remove_suffix(1);
    ws_.binary(binary);
    ws_.async_write(
        asio::buffer(bytes.data(), bytes.size()),
        [self = shared_this()](const error_code& ec, size_t n) { self->on_write_done(ec, n); });
  }

  void close_transport(CloseKind kind) override {
    websocket::close_reason reason;
    switch (kind) {
      case CloseKind::kRefused:
        reason = websocket::close_reason(websocket::close_code::try_again_later, "client limit");
        break;
      case CloseKind::kBadMessage:
        reason = websocket::close_reason(websocket::close_code::policy_error, "bad message");
        break;
      case CloseKind::kShutdown:
        reason = websocket::close_reason(websocket::close_code::going_away, "server stopping");
        break;
    }
    ws_.async_close(reason, [self = shared_this()](const error_code& ec) {
      self->finish(ec ? "closed (" + ec.message() + ")" : std::string("closed"));
    });
  }

  void abort_transport() override { beast::get_lowest_layer(ws_).close(); }

  std::shared_ptr<WebSocketSession> shared_this() {
    return std::static_pointer_cast<WebSocketSession>(shared_from_this());
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
};

}  // namespace

std::shared_ptr<Session> make_websocket_session(ServerCore& core, tcp::socket socket,
                                                std::string peer, bool counted) {
  return std::make_shared<WebSocketSession>(core, std::move(socket), std::move(peer), counted);
}

}  // namespace ego3dpose::publish
