#include <optional>
#include <stdexcept>
#include <vector>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <fmt/format.h>

#include <ego3dpose/publish/client.hpp>

namespace ego3dpose::publish {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using error_code = boost::system::error_code;

struct PoseClient::Impl {
  asio::io_context io;
  tcp::socket socket{io};
  std::vector<uint8_t> pending;  // received bytes not yet decoded
  std::vector<uint8_t> chunk = std::vector<uint8_t>(16384);
  HelloMessage hello;
  Format format = Format::kBinary;
  std::string address;

  // Runs one asynchronous operation to completion or until the timeout (then cancels it).
  template <typename Start>
  std::optional<error_code> run(Start&& start, std::chrono::milliseconds timeout) {
    std::optional<error_code> result;
    start(result);
    io.restart();
    io.run_for(timeout);
    if (!result) {
      error_code ignored;
      socket.cancel(ignored);
      io.restart();
      io.run();
      return std::nullopt;
    }
    return result;
  }

  Result<ServerMessage> read(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (!pending.empty()) {
        const uint8_t first = pending.front();
        Scan<ServerMessage> scan = scan_server_stream(pending.data(), pending.size());
        if (scan.status == ScanStatus::kError) return Result<ServerMessage>::failure(scan.error);
        if (scan.status != ScanStatus::kNeedMore) {
          pending.erase(pending.begin(),
                        pending.begin() + static_cast<std::ptrdiff_t>(scan.consumed));
          if (scan.status == ScanStatus::kMessage) {
            format = first == '{' ? Format::kJson : Format::kBinary;
            return std::move(*scan.message);
          }
          continue;
        }
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return Result<ServerMessage>::failure("timeout");
      size_t received = 0;
      const auto ec = run(
          [&](std::optional<error_code>& out) {
            socket.async_read_some(asio::buffer(chunk), [&](const error_code& e, size_t n) {
              received = n;
              out = e;
            });
          },
          left);
      if (!ec) return Result<ServerMessage>::failure("timeout");
      if (*ec == asio::error::eof) return Result<ServerMessage>::failure("closed");
      if (*ec) return Result<ServerMessage>::failure(ec->message());
      pending.insert(pending.end(), chunk.begin(),
                     chunk.begin() + static_cast<std::ptrdiff_t>(received));
    }
  }

  bool send_raw(std::string_view bytes, std::chrono::milliseconds timeout, std::string* error) {
    const auto ec = run(
        [&](std::optional<error_code>& out) {
          asio::async_write(socket, asio::buffer(bytes.data(), bytes.size()),
                            [&](const error_code& e, size_t) { out = e; });
        },
        timeout);
    if (ec && !*ec) return true;
    if (error) *error = ec ? ec->message() : "timeout";
    return false;
  }
};

PoseClient::PoseClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PoseClient::~PoseClient() = default;

std::unique_ptr<PoseClient> PoseClient::connect(const std::string& host, uint16_t port,
                                                std::chrono::milliseconds timeout) {
  auto impl = std::make_unique<Impl>();
  impl->address = fmt::format("{}:{}", host, port);
  error_code ec;
  tcp::resolver resolver(impl->io);
  const auto endpoints = resolver.resolve(host, std::to_string(port), ec);
  if (ec)
    throw std::runtime_error(fmt::format("cannot resolve {}: {}", impl->address, ec.message()));
  const auto connected = impl->run(
      [&](std::optional<error_code>& out) {
        asio::async_connect(impl->socket, endpoints,
                            [&](const error_code& e, const tcp::endpoint&) { out = e; });
      },
      timeout);
  if (!connected) throw std::runtime_error(fmt::format("connecting to {}: timeout", impl->address));
  if (*connected) {
    throw std::runtime_error(
        fmt::format("connecting to {}: {}", impl->address, connected->message()));
  }
  impl->socket.set_option(tcp::no_delay(true), ec);
  Result<ServerMessage> first = impl->read(timeout);
  if (!first) {
    throw std::runtime_error(fmt::format("{}: no hello: {}", impl->address, first.error()));
  }
  if (const auto* error = std::get_if<ErrorMessage>(&first.value())) {
    throw std::runtime_error(fmt::format("{} refused the connection: {} ({})", impl->address,
                                         error->message, error_code_name(error->code)));
  }
  const auto* hello = std::get_if<HelloMessage>(&first.value());
  if (hello == nullptr) throw std::runtime_error(impl->address + ": first message is not a hello");
  impl->hello = *hello;
  return std::unique_ptr<PoseClient>(new PoseClient(std::move(impl)));
}

const HelloMessage& PoseClient::hello() const {
  return impl_->hello;
}
Format PoseClient::format() const {
  return impl_->format;
}

Result<ServerMessage> PoseClient::read(std::chrono::milliseconds timeout) {
  return impl_->read(timeout);
}

Result<PoseFrame> PoseClient::read_pose(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    Result<ServerMessage> message = impl_->read(std::max(left, std::chrono::milliseconds(0)));
    if (!message) return Result<PoseFrame>::failure(message.error());
    if (auto* pose = std::get_if<PoseFrame>(&message.value())) return *pose;
    if (const auto* error = std::get_if<ErrorMessage>(&message.value())) {
      return Result<PoseFrame>::failure(
          fmt::format("server error {}: {}", error_code_name(error->code), error->message));
    }
    if (const auto* hello = std::get_if<HelloMessage>(&message.value())) impl_->hello = *hello;
  }
}

bool PoseClient::send(const ClientMessage& message, Format encoding,
                      std::chrono::milliseconds timeout, std::string* error) {
  const std::string bytes =
      encoding == Format::kBinary ? encode_binary(message) : encode_json(message);
  return impl_->send_raw(bytes, timeout, error);
}

bool PoseClient::send_raw(std::string_view bytes, std::chrono::milliseconds timeout,
                          std::string* error) {
  return impl_->send_raw(bytes, timeout, error);
}

void PoseClient::close() {
  error_code ec;
  impl_->socket.shutdown(tcp::socket::shutdown_both, ec);
  impl_->socket.close(ec);
}

}  // namespace ego3dpose::publish
