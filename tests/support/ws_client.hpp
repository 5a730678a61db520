#pragma once
// A blocking WebSocket client (Beast's client side) whose every operation has a deadline, for
// tests of the WebSocket server and the daemon.

#include <chrono>
#include <optional>
#include <stdexcept>
#include <string>

// GCC 12 reports -Wnull-dereference inside Asio's scheduler after inlining (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#pragma GCC diagnostic pop

namespace ego3dpose::test {

class WsClient {
 public:
  using error_code = boost::beast::error_code;

  explicit WsClient(uint16_t port, std::chrono::seconds timeout = std::chrono::seconds(5))
      : timeout_(timeout) {
    namespace asio = boost::asio;
    boost::beast::get_lowest_layer(ws_).expires_after(timeout_);
    std::optional<error_code> result;
    boost::beast::get_lowest_layer(ws_).async_connect(
        asio::ip::tcp::endpoint(asio::ip::make_address("127.0.0.1"), port),
        [&](const error_code& ec) { result = ec; });
    wait(result);
    if (*result) throw std::runtime_error("connect: " + result->message());
    result.reset();
    boost::beast::get_lowest_layer(ws_).expires_after(timeout_);
    ws_.async_handshake("127.0.0.1:" + std::to_string(port), "/",
                        [&](const error_code& ec) { result = ec; });
    wait(result);
    if (*result) throw std::runtime_error("handshake: " + result->message());
  }

  // One message, or the error that ended the connection.
  error_code read(std::string& out) {
    buffer_.consume(buffer_.size());
    boost::beast::get_lowest_layer(ws_).expires_after(timeout_);
    std::optional<error_code> result;
    ws_.async_read(buffer_, [&](const error_code& ec, size_t) { result = ec; });
    wait(result);
    out = boost::beast::buffers_to_string(buffer_.data());
    return *result;
  }

  error_code write_text(const std::string& text) {
    boost::beast::get_lowest_layer(ws_).expires_after(timeout_);
    std::optional<error_code> result;
    ws_.text(true);
    ws_.async_write(boost::asio::buffer(text),
                    [&](const error_code& ec, size_t) { result = ec; });
    wait(result);
    return *result;
  }

  bool got_binary() const { return ws_.got_binary(); }
  boost::beast::websocket::close_reason reason() const { return ws_.reason(); }

 private:
  void wait(const std::optional<error_code>& result) {
    // run_one() returns at once on an io_context that ran out of work before; restart it.
    while (!result) {
      if (io_.run_one() == 0) io_.restart();
    }
  }

  std::chrono::seconds timeout_;
  boost::asio::io_context io_;
  boost::beast::websocket::stream<boost::beast::tcp_stream> ws_{io_};
  boost::beast::flat_buffer buffer_;
};

}  // namespace ego3dpose::test
