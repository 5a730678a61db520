// The WebSocket transport (Boost.Beast): JSON text frames by default, binary frames after a
// subscribe to the binary format. The same port answers plain HTTP GETs with the viewer page's
// files (publish.viewer_root). Kept in its own file so only it compiles Beast.

#include <array>
#include <cctype>
#include <chrono>
#include <fstream>
#include <optional>
#include <sstream>

#include <boost/asio/ip/address.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "session.hpp"

namespace ego3dpose::publish {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

constexpr size_t kMaxRequestHeaderBytes = 8 * 1024;
constexpr size_t kMaxViewerFileBytes = 32 << 20;
// Time to write an HTTP reply (a viewer file) once its request is read.
constexpr auto kHttpReplyTimeout = std::chrono::seconds(10);

struct HttpReply {
  http::status status = http::status::ok;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
};

HttpReply text_reply(http::status status, std::string body) {
  return {status, "text/plain; charset=utf-8", std::move(body)};
}

std::string_view content_type_of(std::string_view name) {
  const auto ends_with = [&](std::string_view suffix) {
    return name.size() >= suffix.size() && name.substr(name.size() - suffix.size()) == suffix;
  };
  if (ends_with(".html")) return "text/html; charset=utf-8";
  if (ends_with(".js")) return "text/javascript; charset=utf-8";
  if (ends_with(".css")) return "text/css; charset=utf-8";
  if (ends_with(".json") || ends_with(".map")) return "application/json";
  if (ends_with(".png")) return "image/png";
  if (ends_with(".svg")) return "image/svg+xml";
  if (ends_with(".ico")) return "image/x-icon";
  if (ends_with(".txt")) return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

// A file of the viewer bundle: one flat name, so no request can reach outside viewer_root.
bool safe_file_name(std::string_view name) {
  if (name.empty() || name.size() > 128 || name.front() == '.') return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

// RFC 6455 §4.2.1: the key is 16 bytes in base64, 24 characters ending in "==".
bool valid_websocket_key(std::string_view key) {
  static constexpr std::string_view kBase64 =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  if (key.size() != 24 || key.substr(22) != "==") return false;
  for (char c : key.substr(0, 22)) {
    if (kBase64.find(c) == std::string_view::npos) return false;
  }
  return std::string_view("AQgw").find(key[21]) != std::string_view::npos;  // 2 spare bits 0
}

// A header value for the log: printable ASCII, at most 100 characters.
std::string printable(std::string_view text) {
  std::string out(text.substr(0, 100));
  for (char& c : out)
    if (c < 0x20 || c > 0x7e) c = '?';
  return out;
}

std::string lowercase(std::string_view text) {
  std::string out(text);
  for (char& c : out)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Whether a browser page from `origin` may open the stream (PublishConfig::allowed_origins):
// listed, or the page this port served itself, reached by an IP address or "localhost" (a
// DNS-rebound name would make Origin and Host agree for a hostile page).
bool origin_allowed(const PublishConfig& config, std::string_view origin, std::string_view host) {
  const std::string o = lowercase(origin);
  for (const std::string& allowed : config.allowed_origins) {
    if (allowed == "*" || lowercase(allowed) == o) return true;
  }
  const std::string h = lowercase(host);
  if (o != "http://" + h) return false;
  std::string name = h;
  if (!name.empty() && name.front() == '[') {
    name = name.substr(1, name.find(']') - 1);
  } else if (const size_t colon = name.rfind(':'); colon != std::string::npos) {
    name = name.substr(0, colon);
  }
  if (name == "localhost") return true;
  error_code ec;
  (void)asio::ip::make_address(name, ec);
  return !ec;
}

HttpReply viewer_reply(const PublishConfig& config, std::string_view target) {
  std::string_view path = target.substr(0, target.find('?'));
  if (path == "/") path = "/index.html";
  if (!config.viewer_enabled) {
    return text_reply(http::status::not_found,
                      "ego3dpose: the viewer page is turned off (publish.viewer_enabled); the "
                      "WebSocket pose stream is on this port\n");
  }
  const std::string_view name = path.empty() ? path : path.substr(1);
  if (path.front() != '/' || !safe_file_name(name)) {
    return text_reply(http::status::not_found, "not found\n");
  }
  const std::string file = config.viewer_root + "/" + std::string(name);
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    if (name == "index.html") {
      return text_reply(http::status::not_found,
                        "ego3dpose: the viewer page is not installed (no " + file +
                            "; set publish.viewer_root); the WebSocket pose stream is on this "
                            "port\n");
    }
    return text_reply(http::status::not_found, "not found\n");
  }
  std::ostringstream body;
  body << in.rdbuf();
  if (!in.good() && !in.eof()) {
    return text_reply(http::status::internal_server_error,
                      "could not read " + std::string(name) + "\n");
  }
  std::string bytes = std::move(body).str();
  if (bytes.size() > kMaxViewerFileBytes) {
    return text_reply(http::status::internal_server_error,
                      std::string(name) + " is too large to serve\n");
  }
  return {http::status::ok, std::string(content_type_of(name)), std::move(bytes)};
}

class WebSocketSession final : public Session {
 public:
  WebSocketSession(ServerCore& core, tcp::socket socket, Peer peer)
      : Session(core, std::move(peer), Transport::kWebSocket, Format::kJson),
        ws_(std::move(socket)) {}

  void start() override {
    // The first request decides: a WebSocket upgrade, or an HTTP GET of a viewer file.
    const auto handshake = std::chrono::milliseconds(core_.config().handshake_timeout_ms);
    beast::get_lowest_layer(ws_).expires_after(handshake);
    parser_.emplace();
    parser_->header_limit(kMaxRequestHeaderBytes);
    parser_->body_limit(0);
    http::async_read(
        ws_.next_layer(), buffer_, *parser_,
        [self = shared_this()](const error_code& ec, size_t) { self->on_request(ec); });
  }

 private:
  void on_request(const error_code& ec) {
    if (finished()) return;
    if (ec) {
      if (!answer_bad_request(ec)) on_handshake(ec);
      return;
    }
    buffer_.consume(buffer_.size());
    // A header that decides who may read poses (Origin) or which page is asked for (Host) must
    // have one value: with two, a check of one and a use of the other could disagree.
    for (const http::field field : {http::field::host, http::field::origin}) {
      if (parser_->get().count(field) > 1) {
        const std::string name(http::to_string(field));
        core_.count_bad_client();
        std::string suffix;
        if (core_.log_allowed(LogKind::kBadRequest, suffix)) {
          log_->warn("client {} (websocket): refused a request with {} {} headers{}", peer(),
                     parser_->get().count(field), name, suffix);
        }
        refuse_http(parser_->get(), http::status::bad_request,
                    "ego3dpose: the " + name + " header may appear only once\n");
        return;
      }
    }
    if (websocket::is_upgrade(parser_->get())) {
      const auto& request = parser_->get();
      const auto target = request.target();
      const std::string_view path(
          target.data(), target.find('?') == target.npos ? target.size() : target.find('?'));
      if (path != "/") {
        refuse_http(
            request, http::status::not_found,
            "ego3dpose: the pose stream is at ws://HOST:PORT/, not " + std::string(path) + "\n");
        return;
      }
      const auto key = request[http::field::sec_websocket_key];
      if (!valid_websocket_key(std::string_view(key.data(), key.size()))) {
        core_.count_bad_client();
        refuse_http(request, http::status::bad_request,
                    "ego3dpose: Sec-WebSocket-Key must be 16 bytes in base64 (RFC 6455 4.2.1)\n");
        return;
      }
      const auto origin = request[http::field::origin];
      const auto host = request[http::field::host];
      if (!origin.empty() &&
          !origin_allowed(core_.config(), std::string_view(origin.data(), origin.size()),
                          std::string_view(host.data(), host.size()))) {
        std::string suffix;
        if (core_.log_allowed(LogKind::kBadRequest, suffix)) {
          log_->warn(
              "client {} (websocket): refused a page from origin '{}' (publish.allowed_origins){}",
              peer(), printable(std::string_view(origin.data(), origin.size())), suffix);
        }
        refuse_http(request, http::status::forbidden,
                    "ego3dpose: pages from " + std::string(origin) +
                        " may not read poses; add the origin to publish.allowed_origins\n");
        return;
      }
      ws_.read_message_max(0);  // no limit in Beast: read() enforces kMaxClientJsonBytes itself
      ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& response) {
        response.set(http::field::server, "ego3dpose");
      }));
      ws_.async_accept(parser_->release(),
                       [self = shared_this()](const error_code& e) { self->on_handshake(e); });
      return;
    }
    serve_http(parser_->release());
  }

  void refuse_http(const http::request<http::empty_body>& request, http::status status,
                   std::string why) {
    mark_http();
    send_reply(request, text_reply(status, std::move(why)), false);
  }

  // A request that did not parse but deserves an answer rather than a dropped connection: a
  // header over the limit (431), a body where none is taken (405 for POST and the like, 413
  // for a GET), or what is not HTTP at all (400). False for the rest (timeouts, a closed
  // connection), which on_handshake() handles.
  bool answer_bad_request(const error_code& ec) {
    if (ec.category() != http::make_error_code(http::error::end_of_stream).category() ||
        ec == http::error::end_of_stream || ec == http::error::partial_message) {
      return false;
    }
    http::request<http::empty_body> request;
    request.version(11);
    HttpReply reply;
    if (ec == http::error::header_limit) {
      reply = text_reply(
          http::status::request_header_fields_too_large,
          "ego3dpose: request headers over " + std::to_string(kMaxRequestHeaderBytes) + " bytes\n");
    } else if (ec == http::error::body_limit) {  // (found with Content-Length, before the body)
      request = parser_->release();
      const bool get_or_head =
          request.method() == http::verb::get || request.method() == http::verb::head;
      reply = get_or_head ? text_reply(http::status::payload_too_large,
                                       "ego3dpose: a request body is not accepted\n")
                          : text_reply(http::status::method_not_allowed, "only GET and HEAD\n");
    } else {
      reply = text_reply(http::status::bad_request,
                         "ego3dpose: not an HTTP request (" + ec.message() + ")\n");
    }
    std::string suffix;
    if (core_.log_allowed(LogKind::kBadRequest, suffix)) {
      log_->warn("client {} (websocket): bad HTTP request ({}), answered {}{}", peer(),
                 ec.message(), static_cast<unsigned>(reply.status), suffix);
    }
    core_.count_bad_client();
    mark_http();
    send_reply(request, std::move(reply), false);
    return true;
  }

  void serve_http(const http::request<http::empty_body>& request) {
    mark_http();
    const bool head = request.method() == http::verb::head;
    HttpReply reply;
    if (request.method() != http::verb::get && !head) {
      reply = text_reply(http::status::method_not_allowed, "only GET and HEAD\n");
    } else {
      const auto target = request.target();
      reply = viewer_reply(core_.config(), std::string_view(target.data(), target.size()));
    }
    send_reply(request, std::move(reply), head);
  }

  void send_reply(const http::request<http::empty_body>& request, HttpReply reply, bool head) {
    log_->debug("client {} (http): {} {} -> {} ({} bytes)", peer(),
                std::string(request.method_string()), std::string(request.target()),
                static_cast<unsigned>(reply.status), reply.body.size());
    response_.emplace(reply.status, request.version());
    response_->set(http::field::server, "ego3dpose");
    response_->set(http::field::content_type, reply.content_type);
    response_->set(http::field::cache_control, "no-cache");
    response_->set("X-Content-Type-Options", "nosniff");
    if (reply.status == http::status::method_not_allowed) {
      response_->set(http::field::allow, "GET, HEAD");
    }
    response_->keep_alive(false);
    response_->content_length(reply.body.size());
    if (!head) response_->body() = std::move(reply.body);
    beast::get_lowest_layer(ws_).expires_after(kHttpReplyTimeout);
    http::async_write(
        ws_.next_layer(), *response_, [self = shared_this()](const error_code& e, size_t) {
          if (e) {
            self->finish("http reply failed (" + e.message() + ")");
            return;
          }
          error_code ignored;
          beast::get_lowest_layer(self->ws_).socket().shutdown(tcp::socket::shutdown_send, ignored);
          self->discard_until_closed();
        });
  }

  // After a reply: read and drop what the client still sends (a refused request's body) until
  // it closes, for at most a second, so that closing with unread input (a TCP reset) cannot
  // destroy the reply before the client has read it.
  void discard_until_closed() {
    beast::get_lowest_layer(ws_).expires_after(std::chrono::seconds(1));
    beast::get_lowest_layer(ws_).async_read_some(
        asio::buffer(discard_), [self = shared_this()](const error_code& e, size_t) {
          if (self->finished()) return;
          if (e) {
            self->finish("http request served");
            return;
          }
          self->discard_until_closed();
        });
  }

  void on_handshake(const error_code& ec) {
    if (finished()) return;
    if (ec) {
      // Not a WebSocket upgrade (or too slow to send one): garbage as far as we are concerned.
      if (ec == beast::error::timeout) {
        core_.count_handshake_timeout();
      } else if (ec != asio::error::eof && ec != http::error::end_of_stream) {
        std::string suffix;
        if (core_.log_allowed(LogKind::kBadRequest, suffix)) {
          log_->warn("client {} (websocket): handshake failed, disconnecting it: {}{}", peer(),
                     ec.message(), suffix);
        }
        core_.count_bad_client();
      }
      finish("handshake failed (" + ec.message() + ")");
      return;
    }
    core_.request_done(this);  // upgraded: now a client, which begin() finds a slot for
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

  // Messages are read piecewise so that an oversized one is answered like any bad message
  // (error, then close 1009) instead of Beast closing before we can say why: at most one byte
  // over the limit is ever buffered.
  void read() {
    const size_t room = kMaxClientJsonBytes + 1 - std::min(buffer_.size(), kMaxClientJsonBytes);
    ws_.async_read_some(buffer_, room, [self = shared_this()](const error_code& ec, size_t) {
      if (self->finished()) return;
      if (ec) {
        // Invalid UTF-8 in a text message (1007), a bad frame (1002): RFC 6455 fails the
        // connection, and Beast has already sent the close frame, so no error message can go out.
        if (ec == websocket::condition::protocol_violation) {
          std::string suffix;
          if (self->core_.log_allowed(LogKind::kBadMessage, suffix)) {
            self->log_->warn(
                "client {} (websocket) broke the WebSocket protocol, disconnecting it: {}{}",
                self->peer(), ec.message(), suffix);
          }
          self->core_.count_bad_client();
        }
        self->on_read_error(ec);
        return;
      }
      if (self->discarding_input()) {
        self->buffer_.consume(self->buffer_.size());
      } else if (self->buffer_.size() > kMaxClientJsonBytes) {
        self->buffer_.consume(self->buffer_.size());
        self->reject_oversized();  // the rest of the message is read and discarded
      } else if (self->ws_.is_message_done()) {
        const auto data = self->buffer_.data();
        self->on_message(std::string_view(static_cast<const char*>(data.data()), data.size()));
        self->buffer_.consume(self->buffer_.size());
      }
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
      case CloseKind::kTooBig:
        reason = websocket::close_reason(websocket::close_code::too_big, "message too big");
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

  int native_socket() override { return beast::get_lowest_layer(ws_).socket().native_handle(); }

  std::shared_ptr<WebSocketSession> shared_this() {
    return std::static_pointer_cast<WebSocketSession>(shared_from_this());
  }

  websocket::stream<beast::tcp_stream> ws_;
  std::array<char, 4096> discard_{};
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::empty_body>> parser_;
  std::optional<http::response<http::string_body>> response_;
};

}  // namespace

std::shared_ptr<Session> make_websocket_session(ServerCore& core, tcp::socket socket, Peer peer) {
  return std::make_shared<WebSocketSession>(core, std::move(socket), std::move(peer));
}

}  // namespace ego3dpose::publish
