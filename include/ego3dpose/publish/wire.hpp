#pragma once
// The pose-streaming wire formats (docs/protocol.md), in one place, as pure functions.
//
// Two encodings of the same messages:
//  - binary: a 12-byte little-endian header (magic "E3DP", protocol version, message type,
//    payload length) followed by the payload;
//  - JSON: one object per message; one line ending in '\n' on TCP (JSON lines), the same text
//    without the newline in a WebSocket text frame.
//
// Server -> client: hello, pose, status, pong, error. Client -> server: subscribe, ping.
// Decoders take untrusted bytes and return a value or an error; they never throw on bad input,
// never read out of bounds and bound every size (issue 8 fuzzes them).
//
// Thread contract: every function here is pure and may be called from any thread.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include <ego3dpose/core/pose_frame.hpp>
#include <ego3dpose/core/skeleton.hpp>

namespace ego3dpose::publish {

// 'E' '3' 'D' 'P' as the first four bytes of every binary message.
inline constexpr uint32_t kMagic = 0x50443345u;
// Bumped only for changes an old reader would misread (docs/protocol.md "Versioning").
inline constexpr uint16_t kProtocolVersion = 1;
// Compatible additions within the version (appended fields, new keys). 1: the pose's per-joint
// confidence and expected error and down in the joints' axes (issue 35). Servers before it
// send 0.
inline constexpr uint16_t kProtocolRevision = 1;
inline constexpr size_t kHeaderBytes = 12;
// Upper bounds a reader enforces before it buffers anything.
inline constexpr size_t kMaxServerPayloadBytes = 64 * 1024;
inline constexpr size_t kMaxClientPayloadBytes = 256;
inline constexpr size_t kMaxClientJsonBytes = 1024;  // one JSON line / WebSocket message
inline constexpr size_t kMaxStringBytes = 4096;      // any string field of a server message
inline constexpr float kMaxRateHz = 1000.0f;

enum class MessageType : uint16_t {
  kHello = 1,
  kPose = 2,
  kStatus = 3,
  kPong = 4,
  kError = 5,
  kFrame = 6,  // the viewer's preview (JSON over WebSocket only)
  kSubscribe = 16,
  kPing = 17,
};

enum class Format : uint8_t { kBinary = 1, kJson = 2 };
const char* format_name(Format format);

// Sent first on every connection: what the numbers in the pose messages mean.
struct HelloMessage {
  uint16_t protocol_version = kProtocolVersion;
  uint16_t revision = kProtocolRevision;
  std::string server;    // e.g. "ego3dpose 0.1.0"
  std::string skeleton;  // "unrealego"
  std::vector<std::string> joint_names;
  std::vector<int> parents;  // index of each joint's parent; the root is its own parent
  std::vector<Limb> limbs;   // the order of PoseFrame::limb_directions
  std::string units = "m";
  std::string frame;  // coordinate conventions, human-readable
  std::string clock;  // what the *_ns timestamps count

  bool operator==(const HelloMessage& other) const;
};

// The hello for a skeleton, with the conventions of PoseFrame (DESIGN "Conventions").
HelloMessage make_hello(const Skeleton& skeleton, std::string server);

struct PongMessage {
  uint64_t token = 0;
  int64_t server_time_ns = 0;  // CLOCK_MONOTONIC when the ping was answered
  bool operator==(const PongMessage& other) const {
    return token == other.token && server_time_ns == other.server_time_ns;
  }
};

enum class ErrorCode : uint16_t {
  kUnknown = 0,
  kClientLimit = 1,   // refused: the server already has its maximum number of clients
  kBadMessage = 2,    // the client sent something unparsable; it is disconnected
  kShuttingDown = 3,  // the server is stopping; the connection closes after this message
};
const char* error_code_name(ErrorCode code);

// The last message before the server closes a connection.
struct ErrorMessage {
  ErrorCode code = ErrorCode::kUnknown;
  std::string message;
  bool operator==(const ErrorMessage& other) const {
    return code == other.code && message == other.message;
  }
};

using ServerMessage =
    std::variant<HelloMessage, PoseFrame, PipelineStatus, PongMessage, ErrorMessage>;
MessageType message_type(const ServerMessage& message);

// Options a client may change at any time; an absent field keeps its current value.
struct SubscribeMessage {
  std::optional<Format> format;      // encoding of the messages the server sends from now on
  std::optional<float> max_rate_hz;  // 0 = every pose; > 0 = at most this many poses per second
  std::optional<bool> status;        // receive status messages (default on)
  std::optional<bool> frames;        // receive preview frames (default off; WebSocket JSON only)
  bool operator==(const SubscribeMessage& other) const {
    return format == other.format && max_rate_hz == other.max_rate_hz && status == other.status &&
           frames == other.frames;
  }
};

struct PingMessage {
  uint64_t token = 0;  // echoed in the pong
  bool operator==(const PingMessage& other) const { return token == other.token; }
};

using ClientMessage = std::variant<SubscribeMessage, PingMessage>;

// A decoded value or the reason the input was rejected.
template <typename T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit, like std::optional
  static Result failure(std::string error) {
    Result result;
    result.error_ = std::move(error);
    return result;
  }
  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  const T& value() const { return *value_; }
  T& value() { return *value_; }
  const std::string& error() const { return error_; }

 private:
  Result() = default;
  std::optional<T> value_;
  std::string error_;
};

// ---- encoders (server messages) ------------------------------------------------------------

std::string encode_binary(const ServerMessage& message);
// One JSON object followed by '\n'.
std::string encode_json(const ServerMessage& message);
std::string encode(const ServerMessage& message, Format format);

// The preview frame, as one JSON object (no trailing newline): the images in base64. It has no
// binary encoding: only browsers ask for it.
std::string encode_preview_json(const PreviewFrame& frame);
std::string base64_encode(std::string_view bytes);

// ---- encoders (client messages), for clients and tests ---------------------------------------

std::string encode_binary(const ClientMessage& message);
std::string encode_json(const ClientMessage& message);  // ends in '\n'

// ---- decoders --------------------------------------------------------------------------------

// One complete binary message (header + payload, nothing after it).
Result<ServerMessage> decode_server_binary(std::string_view bytes);
// One JSON object (a trailing newline is allowed).
Result<ServerMessage> decode_server_json(std::string_view text);

// Incremental framing of a byte stream (a TCP connection).
enum class ScanStatus {
  kNeedMore,  // no complete message yet; read more bytes and scan again from the same start
  kSkip,      // `consumed` bytes of whitespace between messages
  kMessage,   // a message of `consumed` bytes
  kIgnored,   // a well-framed message of a type this version does not know (`consumed` bytes)
  kError,     // the stream is not our protocol; `error` says why; drop the connection
};

template <typename T>
struct Scan {
  ScanStatus status = ScanStatus::kNeedMore;
  size_t consumed = 0;
  std::optional<T> message;
  std::string error;
};

// One complete client message in either encoding (a WebSocket message): a binary frame, or a
// JSON object with optional surrounding whitespace. kNeedMore never comes back: an incomplete
// message is an error.
Scan<ClientMessage> parse_client_message(std::string_view bytes);

// Client -> server stream: each message is a binary frame or a JSON line ('{' ... '\n'); the
// two may be mixed. Never looks past `size` and never asks for more than the size limits.
Scan<ClientMessage> scan_client_stream(const uint8_t* data, size_t size);
// Server -> client stream: binary frames or JSON lines, told apart by their first byte.
Scan<ServerMessage> scan_server_stream(const uint8_t* data, size_t size);

}  // namespace ego3dpose::publish
