#pragma once
// A small blocking client for the TCP protocols (binary and JSON lines; docs/protocol.md), for
// tools and integration tests. It reads either encoding, telling them apart per message, so it
// follows a subscribe that switches format.
//
// Thread contract: thread-bound; one thread uses a client at a time.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include <ego3dpose/publish/wire.hpp>

namespace ego3dpose::publish {

class PoseClient {
 public:
  // Connects to host:port and reads the hello. Throws std::runtime_error naming the address on
  // a refused connection, a timeout, or a first message that is not a hello (an ErrorMessage
  // from a full server is reported with its text).
  static std::unique_ptr<PoseClient> connect(const std::string& host, uint16_t port,
                                             std::chrono::milliseconds timeout);
  ~PoseClient();
  PoseClient(const PoseClient&) = delete;
  PoseClient& operator=(const PoseClient&) = delete;

  const HelloMessage& hello() const;
  // Encoding of the last message read.
  Format format() const;

  // The next message. Fails with "timeout" when none arrives in time, "closed" when the server
  // closed the connection, or the decoder's reason for bad data.
  Result<ServerMessage> read(std::chrono::milliseconds timeout);
  // The next pose, skipping status, pong and hello messages; an error message from the server
  // fails with "server error <code>: <text>".
  Result<PoseFrame> read_pose(std::chrono::milliseconds timeout);

  // Sends a message in the given encoding; false (with the reason in *error) on failure.
  bool send(const ClientMessage& message, Format encoding, std::chrono::milliseconds timeout,
            std::string* error = nullptr);
  // Sends arbitrary bytes (tests of the server's input handling).
  bool send_raw(std::string_view bytes, std::chrono::milliseconds timeout,
                std::string* error = nullptr);

  void close();

 private:
  struct Impl;
  explicit PoseClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace ego3dpose::publish
