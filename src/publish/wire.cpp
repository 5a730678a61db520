// Binary and JSON encodings of the protocol (docs/protocol.md). The JSON text is written by hand
// (fmt) so floats come out in their shortest round-tripping form; it is read with nlohmann::json
// with exceptions off, and every field is type-checked before use.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/publish/wire.hpp>

namespace ego3dpose::publish {
namespace {

using Json = nlohmann::json;

constexpr size_t kPosePayloadBytes =
    8 + 5 * 8 + 4 + 4 + 4 * 3 * (unrealego::kNumJoints + unrealego::kNumLimbs);
// Appended in revision 1: per-joint confidence and expected error, down in the joints' axes.
constexpr size_t kPoseAppendedBytes = 4 * (2 * unrealego::kNumJoints + 3);
constexpr size_t kSubscribePayloadBytes = 8;
constexpr size_t kPingPayloadBytes = 8;
constexpr size_t kPongPayloadBytes = 16;
constexpr size_t kMaxJoints = 256;
constexpr size_t kMaxDropReasons = 256;

// ---- little-endian bytes -----------------------------------------------------------------------

class ByteWriter {
 public:
  explicit ByteWriter(std::string& out) : out_(out) {}
  void u8(uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void u16(uint16_t v) { put(v, 2); }
  void u32(uint32_t v) { put(v, 4); }
  void u64(uint64_t v) { put(v, 8); }
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void i64(int64_t v) { u64(static_cast<uint64_t>(v)); }
  void f32(float v) {
    uint32_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    u32(bits);
  }
  void f64(double v) {
    uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    u64(bits);
  }
  // u16 length + bytes; longer strings are cut at kMaxStringBytes (the reader's limit).
  void str(std::string_view s) {
    const size_t n = std::min(s.size(), kMaxStringBytes);
    u16(static_cast<uint16_t>(n));
    out_.append(s.data(), n);
  }

 private:
  void put(uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i)
      out_.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
  }
  std::string& out_;
};

// Reads within [data, data + size); after the first out-of-bounds read every read fails.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool ok() const { return ok_; }
  size_t remaining() const { return ok_ ? size_ - pos_ : 0; }
  uint8_t u8() { return static_cast<uint8_t>(get(1)); }
  uint16_t u16() { return static_cast<uint16_t>(get(2)); }
  uint32_t u32() { return static_cast<uint32_t>(get(4)); }
  uint64_t u64() { return get(8); }
  int16_t i16() { return static_cast<int16_t>(u16()); }
  int64_t i64() { return static_cast<int64_t>(u64()); }
  float f32() {
    const uint32_t bits = u32();
    float v = 0.0f;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  double f64() {
    const uint64_t bits = u64();
    double v = 0.0;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  std::string str() {
    const size_t n = u16();
    if (!ok_ || n > kMaxStringBytes || n > size_ - pos_) {
      ok_ = false;
      return {};
    }
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return s;
  }

 private:
  uint64_t get(size_t bytes) {
    if (!ok_ || bytes > size_ - pos_) {
      ok_ = false;
      return 0;
    }
    uint64_t v = 0;
    for (size_t i = 0; i < bytes; ++i)
      v |= static_cast<uint64_t>(data_[pos_ + i]) << (8 * i);
    pos_ += bytes;
    return v;
  }
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  bool ok_ = true;
};

const uint8_t* as_bytes(std::string_view s) {
  return reinterpret_cast<const uint8_t*>(s.data());
}

// Header + payload; the payload is written by `body` after a placeholder length.
template <typename Body>
std::string frame(MessageType type, Body&& body) {
  std::string out;
  ByteWriter w(out);
  w.u32(kMagic);
  w.u16(kProtocolVersion);
  w.u16(static_cast<uint16_t>(type));
  w.u32(0);
  body(w);
  const auto length = static_cast<uint32_t>(out.size() - kHeaderBytes);
  for (int i = 0; i < 4; ++i)
    out[8 + static_cast<size_t>(i)] = static_cast<char>((length >> (8 * i)) & 0xffu);
  return out;
}

struct Header {
  uint32_t magic = 0;
  uint16_t version = 0;
  uint16_t type = 0;
  uint32_t length = 0;
};

Header read_header(const uint8_t* data) {
  ByteReader r(data, kHeaderBytes);
  Header h;
  h.magic = r.u32();
  h.version = r.u16();
  h.type = r.u16();
  h.length = r.u32();
  return h;
}

// The first bytes of a binary message must be a prefix of the magic; checked as soon as they
// arrive so garbage is rejected without waiting for a full header.
bool magic_prefix_ok(const uint8_t* data, size_t size) {
  static constexpr uint8_t kMagicBytes[4] = {'E', '3', 'D', 'P'};
  for (size_t i = 0; i < size && i < 4; ++i) {
    if (data[i] != kMagicBytes[i]) return false;
  }
  return true;
}

std::string hex_prefix(const uint8_t* data, size_t size) {
  std::string s;
  for (size_t i = 0; i < size && i < 8; ++i)
    s += fmt::format("{:02x}", data[i]);
  return s;
}

// ---- JSON writing ------------------------------------------------------------------------------

void json_string(std::string& out, std::string_view s) {
  out.push_back('"');
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (u < 0x20) {
          fmt::format_to(std::back_inserter(out), "\\u{:04x}", u);
        } else {
          out.push_back(c);
        }
    }
  }
  out.push_back('"');
}

// JSON has no NaN or infinity: those are written as null and read back as NaN.
template <typename F>
void json_number(std::string& out, F v) {
  if (std::isfinite(v)) {
    fmt::format_to(std::back_inserter(out), "{}", v);
  } else {
    out += "null";
  }
}

void json_int(std::string& out, int64_t v) {
  fmt::format_to(std::back_inserter(out), "{}", v);
}
void json_uint(std::string& out, uint64_t v) {
  fmt::format_to(std::back_inserter(out), "{}", v);
}

void json_key(std::string& out, std::string_view key) {
  if (out.back() != '{') out.push_back(',');
  json_string(out, key);
  out.push_back(':');
}

template <size_t N>
void json_vec3_array(std::string& out, const std::array<float, N>& values) {
  static_assert(N % 3 == 0);
  out.push_back('[');
  for (size_t i = 0; i < N; i += 3) {
    if (i != 0) out.push_back(',');
    out.push_back('[');
    json_number(out, values[i]);
    out.push_back(',');
    json_number(out, values[i + 1]);
    out.push_back(',');
    json_number(out, values[i + 2]);
    out.push_back(']');
  }
  out.push_back(']');
}

template <size_t N>
void json_float_array(std::string& out, const std::array<float, N>& values) {
  out.push_back('[');
  for (size_t i = 0; i < N; ++i) {
    if (i != 0) out.push_back(',');
    json_number(out, values[i]);
  }
  out.push_back(']');
}

// ---- JSON reading (no exceptions: every access is checked first) --------------------------------

const Json* member(const Json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

bool read_string(const Json& object, const char* key, std::string& out) {
  const Json* v = member(object, key);
  if (v == nullptr || !v->is_string()) return false;
  out = v->get_ref<const std::string&>();
  return out.size() <= kMaxStringBytes;
}

bool read_int64(const Json& object, const char* key, int64_t& out) {
  const Json* v = member(object, key);
  if (v == nullptr) return false;
  if (v->is_number_unsigned()) {
    const auto u = v->get<uint64_t>();
    if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return false;
    out = static_cast<int64_t>(u);
    return true;
  }
  if (v->is_number_integer()) {
    out = v->get<int64_t>();
    return true;
  }
  return false;
}

bool read_uint64(const Json& object, const char* key, uint64_t& out) {
  const Json* v = member(object, key);
  if (v == nullptr || !v->is_number_unsigned()) return false;
  out = v->get<uint64_t>();
  return true;
}

// A number, or null for a non-finite value.
bool read_double_value(const Json& v, double& out) {
  if (v.is_null()) {
    out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (!v.is_number()) return false;
  out = v.get<double>();
  return true;
}

bool read_double(const Json& object, const char* key, double& out) {
  const Json* v = member(object, key);
  return v != nullptr && read_double_value(*v, out);
}

template <size_t N>
bool read_vec3_array(const Json& object, const char* key, std::array<float, N>& out) {
  const Json* v = member(object, key);
  if (v == nullptr || !v->is_array() || v->size() != N / 3) return false;
  for (size_t i = 0; i < N / 3; ++i) {
    const Json& row = (*v)[i];
    if (!row.is_array() || row.size() != 3) return false;
    for (size_t k = 0; k < 3; ++k) {
      double d = 0.0;
      if (!read_double_value(row[k], d)) return false;
      out[3 * i + k] = static_cast<float>(d);
    }
  }
  return true;
}

// An optional array of N numbers (or nulls); absent (an older server) leaves `out` as it is.
template <size_t N>
bool read_optional_float_array(const Json& object, const char* key, std::array<float, N>& out) {
  const Json* v = member(object, key);
  if (v == nullptr) return true;
  if (!v->is_array() || v->size() != N) return false;
  for (size_t i = 0; i < N; ++i) {
    double d = 0.0;
    if (!read_double_value((*v)[i], d)) return false;
    out[i] = static_cast<float>(d);
  }
  return true;
}

Json parse_json(std::string_view text) {
  // nlohmann's lexer ends the input at a NUL byte: `{"type":"ping"}\0garbage` would parse.
  if (text.find('\0') != std::string_view::npos) return Json(Json::value_t::discarded);
  return Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
}

std::string_view trim(std::string_view s) {
  const auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && is_space(s.front()))
    s.remove_prefix(1);
  while (!s.empty() && is_space(s.back()))
    s.remove_suffix(1);
  return s;
}

std::optional<Format> format_from_name(std::string_view name) {
  if (name == "binary") return Format::kBinary;
  if (name == "json") return Format::kJson;
  return std::nullopt;
}

ErrorCode error_code_from_name(std::string_view name) {
  for (const ErrorCode code :
       {ErrorCode::kClientLimit, ErrorCode::kBadMessage, ErrorCode::kShuttingDown}) {
    if (name == error_code_name(code)) return code;
  }
  return ErrorCode::kUnknown;
}

// ---- server messages: binary -------------------------------------------------------------------

std::string encode_hello_binary(const HelloMessage& m) {
  return frame(MessageType::kHello, [&](ByteWriter& w) {
    w.u16(m.protocol_version);
    w.u16(static_cast<uint16_t>(m.joint_names.size()));
    w.u16(static_cast<uint16_t>(m.limbs.size()));
    w.u16(m.revision);  // reserved (0) before revision 1
    w.str(m.server);
    w.str(m.skeleton);
    w.str(m.units);
    w.str(m.frame);
    w.str(m.clock);
    for (size_t j = 0; j < m.joint_names.size(); ++j) {
      w.str(m.joint_names[j]);
      w.i16(static_cast<int16_t>(j < m.parents.size() ? m.parents[j] : static_cast<int>(j)));
    }
    for (const Limb& limb : m.limbs) {
      w.i16(static_cast<int16_t>(limb.parent));
      w.i16(static_cast<int16_t>(limb.child));
    }
  });
}

std::string encode_pose_binary(const PoseFrame& p) {
  return frame(MessageType::kPose, [&](ByteWriter& w) {
    w.u64(p.sequence);
    w.i64(p.times.capture_ns);
    w.i64(p.times.dequeued_ns);
    w.i64(p.times.preprocessed_ns);
    w.i64(p.times.inferred_ns);
    w.i64(p.times.published_ns);
    w.f32(p.confidence);
    w.u8(p.valid ? 1 : 0);
    w.u8(static_cast<uint8_t>(unrealego::kNumJoints));
    w.u8(static_cast<uint8_t>(unrealego::kNumLimbs));
    w.u8(0);
    for (const float v : p.joints_m)
      w.f32(v);
    for (const float v : p.limb_directions)
      w.f32(v);
    // Appended in protocol 1, revision 1 (issue 35): a reader that predates them stops here.
    for (const float v : p.joint_confidence)
      w.f32(v);
    for (const float v : p.joint_error_mm)
      w.f32(v);
    for (const float v : p.down_joints)
      w.f32(v);
  });
}

std::string encode_status_binary(const PipelineStatus& s) {
  return frame(MessageType::kStatus, [&](ByteWriter& w) {
    w.i64(s.time_ns);
    w.f64(s.frames_in_per_s);
    w.f64(s.frames_out_per_s);
    w.f64(s.latency_p50_ms);
    w.f64(s.latency_p99_ms);
    w.u32(s.clients);
    const size_t drops = std::min(s.drops.size(), kMaxDropReasons);
    w.u16(static_cast<uint16_t>(drops));
    w.u16(0);
    w.str(s.state);
    w.str(s.source);
    size_t written = 0;
    for (const auto& [reason, count] : s.drops) {
      if (written++ == drops) break;
      w.str(reason);
      w.u64(count);
    }
    // Appended in protocol 1 (issue 38; a reader that predates it stops at the drops), then in
    // revision 1 (issue 35).
    for (const auto* counters : {&s.connections, &s.imu}) {
      const size_t count = std::min(counters->size(), kMaxDropReasons);
      w.u16(static_cast<uint16_t>(count));
      written = 0;
      for (const auto& [name, value] : *counters) {
        if (written++ == count) break;
        w.str(name);
        w.u64(value);
      }
    }
  });
}

Result<ServerMessage> decode_hello_payload(ByteReader& r) {
  HelloMessage m;
  m.protocol_version = r.u16();
  const size_t joints = r.u16();
  const size_t limbs = r.u16();
  m.revision = r.u16();
  if (joints > kMaxJoints || limbs > kMaxJoints) {
    return Result<ServerMessage>::failure("hello: too many joints or limbs");
  }
  m.server = r.str();
  m.skeleton = r.str();
  m.units = r.str();
  m.frame = r.str();
  m.clock = r.str();
  for (size_t j = 0; j < joints && r.ok(); ++j) {
    m.joint_names.push_back(r.str());
    m.parents.push_back(r.i16());
  }
  for (size_t l = 0; l < limbs && r.ok(); ++l) {
    Limb limb;
    limb.parent = r.i16();
    limb.child = r.i16();
    m.limbs.push_back(limb);
  }
  if (!r.ok()) return Result<ServerMessage>::failure("hello: payload truncated");
  return ServerMessage{std::move(m)};
}

Result<ServerMessage> decode_pose_payload(ByteReader& r) {
  if (r.remaining() < kPosePayloadBytes) {
    return Result<ServerMessage>::failure(
        fmt::format("pose: payload of {} bytes, need {}", r.remaining(), kPosePayloadBytes));
  }
  PoseFrame p;
  p.sequence = r.u64();
  p.times.capture_ns = r.i64();
  p.times.dequeued_ns = r.i64();
  p.times.preprocessed_ns = r.i64();
  p.times.inferred_ns = r.i64();
  p.times.published_ns = r.i64();
  p.confidence = r.f32();
  p.valid = r.u8() != 0;
  const int joints = r.u8();
  const int limbs = r.u8();
  r.u8();
  if (joints != unrealego::kNumJoints || limbs != unrealego::kNumLimbs) {
    return Result<ServerMessage>::failure(
        fmt::format("pose: {} joints and {} limbs, this reader knows {} and {}", joints, limbs,
                    unrealego::kNumJoints, unrealego::kNumLimbs));
  }
  for (float& v : p.joints_m)
    v = r.f32();
  for (float& v : p.limb_directions)
    v = r.f32();
  // An older server's pose ends here; the appended fields then stay NaN (unknown).
  if (r.remaining() >= kPoseAppendedBytes) {
    for (float& v : p.joint_confidence)
      v = r.f32();
    for (float& v : p.joint_error_mm)
      v = r.f32();
    for (float& v : p.down_joints)
      v = r.f32();
  }
  return ServerMessage{p};
}

Result<ServerMessage> decode_status_payload(ByteReader& r) {
  PipelineStatus s;
  s.time_ns = r.i64();
  s.frames_in_per_s = r.f64();
  s.frames_out_per_s = r.f64();
  s.latency_p50_ms = r.f64();
  s.latency_p99_ms = r.f64();
  s.clients = r.u32();
  const size_t drops = r.u16();
  r.u16();
  s.state = r.str();
  s.source = r.str();
  if (drops > kMaxDropReasons)
    return Result<ServerMessage>::failure("status: too many drop reasons");
  for (size_t i = 0; i < drops && r.ok(); ++i) {
    std::string reason = r.str();
    const uint64_t count = r.u64();
    s.drops[reason] = count;
  }
  if (!r.ok()) return Result<ServerMessage>::failure("status: payload truncated");
  // Appended counters, from servers that send them: the connections', then the IMU's.
  for (auto* counters : {&s.connections, &s.imu}) {
    if (r.remaining() == 0) break;
    const size_t count = r.u16();
    if (count > kMaxDropReasons) return Result<ServerMessage>::failure("status: too many counters");
    for (size_t i = 0; i < count && r.ok(); ++i) {
      std::string name = r.str();
      (*counters)[name] = r.u64();
    }
    if (!r.ok()) return Result<ServerMessage>::failure("status: payload truncated");
  }
  return ServerMessage{std::move(s)};
}

// Decodes the payload of a known server message type; nullopt for an unknown type.
std::optional<Result<ServerMessage>> decode_server_payload(uint16_t type, const uint8_t* payload,
                                                           size_t size) {
  ByteReader r(payload, size);
  switch (static_cast<MessageType>(type)) {
    case MessageType::kHello:
      return decode_hello_payload(r);
    case MessageType::kPose:
      return decode_pose_payload(r);
    case MessageType::kStatus:
      return decode_status_payload(r);
    case MessageType::kPong: {
      if (size < kPongPayloadBytes)
        return Result<ServerMessage>::failure("pong: payload truncated");
      PongMessage m;
      m.token = r.u64();
      m.server_time_ns = r.i64();
      return Result<ServerMessage>(ServerMessage{m});
    }
    case MessageType::kError: {
      ErrorMessage m;
      const uint16_t code = r.u16();
      m.code = code <= static_cast<uint16_t>(ErrorCode::kShuttingDown)
                   ? static_cast<ErrorCode>(code)
                   : ErrorCode::kUnknown;
      m.message = r.str();
      if (!r.ok()) return Result<ServerMessage>::failure("error: payload truncated");
      return Result<ServerMessage>(ServerMessage{std::move(m)});
    }
    default:
      return std::nullopt;
  }
}

// ---- server messages: JSON ---------------------------------------------------------------------

std::string encode_hello_json(const HelloMessage& m) {
  std::string out = "{";
  json_key(out, "type");
  json_string(out, "hello");
  json_key(out, "protocol");
  json_uint(out, m.protocol_version);
  json_key(out, "revision");
  json_uint(out, m.revision);
  json_key(out, "server");
  json_string(out, m.server);
  json_key(out, "skeleton");
  json_string(out, m.skeleton);
  json_key(out, "units");
  json_string(out, m.units);
  json_key(out, "frame");
  json_string(out, m.frame);
  json_key(out, "clock");
  json_string(out, m.clock);
  json_key(out, "joints");
  out.push_back('[');
  for (size_t j = 0; j < m.joint_names.size(); ++j) {
    if (j != 0) out.push_back(',');
    out.push_back('{');
    json_key(out, "name");
    json_string(out, m.joint_names[j]);
    json_key(out, "parent");
    json_int(out, j < m.parents.size() ? m.parents[j] : static_cast<int64_t>(j));
    out.push_back('}');
  }
  out.push_back(']');
  json_key(out, "limbs");
  out.push_back('[');
  for (size_t l = 0; l < m.limbs.size(); ++l) {
    if (l != 0) out.push_back(',');
    out.push_back('[');
    json_int(out, m.limbs[l].parent);
    out.push_back(',');
    json_int(out, m.limbs[l].child);
    out.push_back(']');
  }
  out += "]}\n";
  return out;
}

std::string encode_pose_json(const PoseFrame& p) {
  std::string out;
  out.reserve(1600);
  out = "{";
  json_key(out, "type");
  json_string(out, "pose");
  json_key(out, "seq");
  json_uint(out, p.sequence);
  json_key(out, "t_capture_ns");
  json_int(out, p.times.capture_ns);
  json_key(out, "t_dequeued_ns");
  json_int(out, p.times.dequeued_ns);
  json_key(out, "t_preprocessed_ns");
  json_int(out, p.times.preprocessed_ns);
  json_key(out, "t_inferred_ns");
  json_int(out, p.times.inferred_ns);
  json_key(out, "t_published_ns");
  json_int(out, p.times.published_ns);
  json_key(out, "valid");
  out += p.valid ? "true" : "false";
  json_key(out, "confidence");
  json_number(out, p.confidence);
  json_key(out, "joints");
  json_vec3_array(out, p.joints_m);
  json_key(out, "limb_directions");
  json_vec3_array(out, p.limb_directions);
  json_key(out, "joint_confidence");
  json_float_array(out, p.joint_confidence);
  json_key(out, "joint_error_mm");
  json_float_array(out, p.joint_error_mm);
  json_key(out, "down");
  json_float_array(out, p.down_joints);
  out += "}\n";
  return out;
}

std::string encode_status_json(const PipelineStatus& s) {
  std::string out = "{";
  json_key(out, "type");
  json_string(out, "status");
  json_key(out, "time_ns");
  json_int(out, s.time_ns);
  json_key(out, "state");
  json_string(out, s.state);
  json_key(out, "source");
  json_string(out, s.source);
  json_key(out, "frames_in_per_s");
  json_number(out, s.frames_in_per_s);
  json_key(out, "frames_out_per_s");
  json_number(out, s.frames_out_per_s);
  json_key(out, "latency_p50_ms");
  json_number(out, s.latency_p50_ms);
  json_key(out, "latency_p99_ms");
  json_number(out, s.latency_p99_ms);
  json_key(out, "drops");
  out.push_back('{');
  for (const auto& [reason, count] : s.drops) {
    json_key(out, reason);
    json_uint(out, count);
  }
  out.push_back('}');
  json_key(out, "clients");
  json_uint(out, s.clients);
  for (const auto& [key, counters] :
       {std::pair{"connections", &s.connections}, std::pair{"imu", &s.imu}}) {
    if (counters->empty()) continue;
    json_key(out, key);
    out.push_back('{');
    for (const auto& [name, count] : *counters) {
      json_key(out, name);
      json_uint(out, count);
    }
    out.push_back('}');
  }
  out += "}\n";
  return out;
}

Result<ServerMessage> decode_hello_json(const Json& j) {
  HelloMessage m;
  int64_t version = 0;
  const Json* joints = member(j, "joints");
  const Json* limbs = member(j, "limbs");
  if (!read_int64(j, "protocol", version) || version < 0 || version > 0xffff ||
      !read_string(j, "server", m.server) || !read_string(j, "skeleton", m.skeleton) ||
      !read_string(j, "units", m.units) || !read_string(j, "frame", m.frame) ||
      !read_string(j, "clock", m.clock) || joints == nullptr || !joints->is_array() ||
      joints->size() > kMaxJoints || limbs == nullptr || !limbs->is_array() ||
      limbs->size() > kMaxJoints) {
    return Result<ServerMessage>::failure("hello: missing or mistyped field");
  }
  m.protocol_version = static_cast<uint16_t>(version);
  int64_t revision = 0;  // absent from servers before revision 1
  if (member(j, "revision") != nullptr &&
      (!read_int64(j, "revision", revision) || revision < 0 || revision > 0xffff)) {
    return Result<ServerMessage>::failure("hello: mistyped revision");
  }
  m.revision = static_cast<uint16_t>(revision);
  for (const Json& joint : *joints) {
    std::string name;
    int64_t parent = 0;
    if (!joint.is_object() || !read_string(joint, "name", name) ||
        !read_int64(joint, "parent", parent) || parent < 0 ||
        parent >= static_cast<int64_t>(kMaxJoints)) {
      return Result<ServerMessage>::failure("hello: bad joint entry");
    }
    m.joint_names.push_back(std::move(name));
    m.parents.push_back(static_cast<int>(parent));
  }
  for (const Json& limb : *limbs) {
    if (!limb.is_array() || limb.size() != 2 || !limb[0].is_number_integer() ||
        !limb[1].is_number_integer()) {
      return Result<ServerMessage>::failure("hello: bad limb entry");
    }
    const auto parent = limb[0].get<int64_t>();
    const auto child = limb[1].get<int64_t>();
    if (parent < 0 || child < 0 || parent >= static_cast<int64_t>(kMaxJoints) ||
        child >= static_cast<int64_t>(kMaxJoints)) {
      return Result<ServerMessage>::failure("hello: limb index out of range");
    }
    m.limbs.push_back(Limb{static_cast<int>(parent), static_cast<int>(child)});
  }
  return ServerMessage{std::move(m)};
}

Result<ServerMessage> decode_pose_json(const Json& j) {
  PoseFrame p;
  double confidence = 0.0;
  const Json* valid = member(j, "valid");
  if (!read_uint64(j, "seq", p.sequence) || !read_int64(j, "t_capture_ns", p.times.capture_ns) ||
      !read_int64(j, "t_dequeued_ns", p.times.dequeued_ns) ||
      !read_int64(j, "t_preprocessed_ns", p.times.preprocessed_ns) ||
      !read_int64(j, "t_inferred_ns", p.times.inferred_ns) ||
      !read_int64(j, "t_published_ns", p.times.published_ns) || valid == nullptr ||
      !valid->is_boolean() || !read_double(j, "confidence", confidence) ||
      !read_vec3_array(j, "joints", p.joints_m) ||
      !read_vec3_array(j, "limb_directions", p.limb_directions) ||
      !read_optional_float_array(j, "joint_confidence", p.joint_confidence) ||
      !read_optional_float_array(j, "joint_error_mm", p.joint_error_mm) ||
      !read_optional_float_array(j, "down", p.down_joints)) {
    return Result<ServerMessage>::failure("pose: missing or mistyped field");
  }
  p.valid = valid->get<bool>();
  p.confidence = static_cast<float>(confidence);
  return ServerMessage{p};
}

Result<ServerMessage> decode_status_json(const Json& j) {
  PipelineStatus s;
  uint64_t clients = 0;
  const Json* drops = member(j, "drops");
  if (!read_int64(j, "time_ns", s.time_ns) || !read_string(j, "state", s.state) ||
      !read_string(j, "source", s.source) ||
      !read_double(j, "frames_in_per_s", s.frames_in_per_s) ||
      !read_double(j, "frames_out_per_s", s.frames_out_per_s) ||
      !read_double(j, "latency_p50_ms", s.latency_p50_ms) ||
      !read_double(j, "latency_p99_ms", s.latency_p99_ms) || !read_uint64(j, "clients", clients) ||
      clients > std::numeric_limits<uint32_t>::max() || drops == nullptr || !drops->is_object() ||
      drops->size() > kMaxDropReasons) {
    return Result<ServerMessage>::failure("status: missing or mistyped field");
  }
  s.clients = static_cast<uint32_t>(clients);
  for (const auto& [reason, count] : drops->items()) {
    if (!count.is_number_unsigned())
      return Result<ServerMessage>::failure("status: bad drop count");
    s.drops[reason] = count.get<uint64_t>();
  }
  // Absent from older servers (and `imu` without an IMU).
  for (const auto& [key, counters] :
       {std::pair{"connections", &s.connections}, std::pair{"imu", &s.imu}}) {
    const Json* object = member(j, key);
    if (object == nullptr) continue;
    if (!object->is_object() || object->size() > kMaxDropReasons)
      return Result<ServerMessage>::failure(fmt::format("status: \"{}\" is not an object", key));
    for (const auto& [name, count] : object->items()) {
      if (!count.is_number_unsigned())
        return Result<ServerMessage>::failure(fmt::format("status: bad \"{}\" count", key));
      (*counters)[name] = count.get<uint64_t>();
    }
  }
  return ServerMessage{std::move(s)};
}

// nullopt for an unknown "type" (ignored by readers, for forward compatibility).
std::optional<Result<ServerMessage>> decode_server_json_object(const Json& j) {
  std::string type;
  if (!j.is_object() || !read_string(j, "type", type)) {
    return Result<ServerMessage>::failure("not a JSON object with a string \"type\"");
  }
  if (type == "hello") return decode_hello_json(j);
  if (type == "pose") return decode_pose_json(j);
  if (type == "status") return decode_status_json(j);
  if (type == "pong") {
    PongMessage m;
    if (!read_uint64(j, "token", m.token) || !read_int64(j, "time_ns", m.server_time_ns)) {
      return Result<ServerMessage>::failure("pong: missing or mistyped field");
    }
    return Result<ServerMessage>(ServerMessage{m});
  }
  if (type == "error") {
    ErrorMessage m;
    std::string code;
    if (!read_string(j, "code", code) || !read_string(j, "message", m.message)) {
      return Result<ServerMessage>::failure("error: missing or mistyped field");
    }
    m.code = error_code_from_name(code);
    return Result<ServerMessage>(ServerMessage{std::move(m)});
  }
  return std::nullopt;
}

// ---- client messages ---------------------------------------------------------------------------

template <typename T>
Scan<T> scan_error(std::string error) {
  Scan<T> scan;
  scan.status = ScanStatus::kError;
  scan.error = std::move(error);
  return scan;
}

template <typename T>
Scan<T> scan_message(T message, size_t consumed) {
  Scan<T> scan;
  scan.status = ScanStatus::kMessage;
  scan.consumed = consumed;
  scan.message = std::move(message);
  return scan;
}

template <typename T>
Scan<T> scan_ignored(size_t consumed) {
  Scan<T> scan;
  scan.status = ScanStatus::kIgnored;
  scan.consumed = consumed;
  return scan;
}

bool valid_rate(float hz) {
  return std::isfinite(hz) && hz >= 0.0f && hz <= kMaxRateHz;
}

// Parses untrusted JSON like parse_json(), and names the first key an object repeats: nlohmann
// keeps the last value of a repeated key, so `{"type":"ping","type":"subscribe"}` would be taken
// as a subscribe whichever value the client meant.
Json parse_json_unique_keys(std::string_view text, std::string& repeated_key) {
  if (text.find('\0') != std::string_view::npos) return Json(Json::value_t::discarded);
  std::vector<std::vector<std::string>> keys_by_depth;  // keys of each open object
  const auto check = [&](int /*depth*/, Json::parse_event_t event, Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
        keys_by_depth.emplace_back();
        break;
      case Json::parse_event_t::object_end:
        if (!keys_by_depth.empty()) keys_by_depth.pop_back();
        break;
      case Json::parse_event_t::key: {
        if (keys_by_depth.empty() || !parsed.is_string()) break;
        std::vector<std::string>& keys = keys_by_depth.back();
        const auto& key = parsed.get_ref<const std::string&>();
        // A message is at most kMaxClientJsonBytes, so a linear search stays short.
        if (repeated_key.empty() && std::find(keys.begin(), keys.end(), key) != keys.end()) {
          repeated_key = key;
        }
        keys.push_back(key);
        break;
      }
      default:
        break;
    }
    return true;
  };
  return Json::parse(text.begin(), text.end(), check, /*allow_exceptions=*/false);
}

// A JSON client message (without its newline); `consumed` is filled in by the caller.
Scan<ClientMessage> parse_client_json(std::string_view text) {
  std::string repeated_key;
  const Json j = parse_json_unique_keys(text, repeated_key);
  if (j.is_discarded()) return scan_error<ClientMessage>("not valid JSON");
  if (!repeated_key.empty()) {
    // The key goes into the log and the error message: printable ASCII only, and short.
    std::string shown = repeated_key.substr(0, 64);
    for (char& c : shown)
      if (c < 0x20 || c > 0x7e) c = '?';
    return scan_error<ClientMessage>(
        fmt::format("the key \"{}\" appears twice in one object", shown));
  }
  std::string type;
  if (!j.is_object() || !read_string(j, "type", type)) {
    return scan_error<ClientMessage>("not a JSON object with a string \"type\"");
  }
  if (type == "subscribe") {
    SubscribeMessage m;
    if (const Json* v = member(j, "format")) {
      if (!v->is_string())
        return scan_error<ClientMessage>("subscribe: \"format\" is not a string");
      m.format = format_from_name(v->get_ref<const std::string&>());
      if (!m.format)
        return scan_error<ClientMessage>("subscribe: \"format\" must be binary or json");
    }
    if (const Json* v = member(j, "max_rate_hz")) {
      if (!v->is_number())
        return scan_error<ClientMessage>("subscribe: \"max_rate_hz\" is not a number");
      const auto hz = static_cast<float>(v->get<double>());
      if (!valid_rate(hz)) {
        return scan_error<ClientMessage>(
            fmt::format("subscribe: \"max_rate_hz\" must be 0..{}", kMaxRateHz));
      }
      m.max_rate_hz = hz;
    }
    if (const Json* v = member(j, "status")) {
      if (!v->is_boolean())
        return scan_error<ClientMessage>("subscribe: \"status\" is not a boolean");
      m.status = v->get<bool>();
    }
    if (const Json* v = member(j, "frames")) {
      if (!v->is_boolean())
        return scan_error<ClientMessage>("subscribe: \"frames\" is not a boolean");
      m.frames = v->get<bool>();
    }
    return scan_message<ClientMessage>(m, 0);
  }
  if (type == "ping") {
    PingMessage m;
    if (const Json* v = member(j, "token")) {
      if (!v->is_number_unsigned()) {
        return scan_error<ClientMessage>("ping: \"token\" must be a non-negative integer");
      }
      m.token = v->get<uint64_t>();
    }
    return scan_message<ClientMessage>(m, 0);
  }
  return scan_ignored<ClientMessage>(0);
}

// A binary client message whose header is complete and whose payload lies in the buffer.
Scan<ClientMessage> parse_client_payload(uint16_t type, const uint8_t* payload, size_t size) {
  ByteReader r(payload, size);
  switch (static_cast<MessageType>(type)) {
    case MessageType::kSubscribe: {
      if (size < kSubscribePayloadBytes)
        return scan_error<ClientMessage>("subscribe: payload truncated");
      SubscribeMessage m;
      const uint8_t format = r.u8();
      const uint8_t status = r.u8();
      const uint8_t frames = r.u8();  // a reserved byte before frames existed: 0 = unchanged
      r.u8();
      const float hz = r.f32();
      if (format == 1 || format == 2) {
        m.format = static_cast<Format>(format);
      } else if (format != 0) {
        return scan_error<ClientMessage>(fmt::format("subscribe: unknown format {}", format));
      }
      if (status == 1 || status == 2) {
        m.status = status == 1;
      } else if (status != 0) {
        return scan_error<ClientMessage>(fmt::format("subscribe: bad status flag {}", status));
      }
      if (frames == 1 || frames == 2) {
        m.frames = frames == 1;
      } else if (frames != 0) {
        return scan_error<ClientMessage>(fmt::format("subscribe: bad frames flag {}", frames));
      }
      if (hz == -1.0f) {
        // unchanged
      } else if (valid_rate(hz)) {
        m.max_rate_hz = hz;
      } else {
        return scan_error<ClientMessage>(
            fmt::format("subscribe: max_rate_hz must be 0..{} or -1", kMaxRateHz));
      }
      return scan_message<ClientMessage>(m, 0);
    }
    case MessageType::kPing: {
      if (size < kPingPayloadBytes) return scan_error<ClientMessage>("ping: payload truncated");
      return scan_message<ClientMessage>(PingMessage{r.u64()}, 0);
    }
    default:
      return scan_ignored<ClientMessage>(0);
  }
}

bool is_space(uint8_t c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

// Whitespace between messages (JSON lines' newlines, a keep-alive from `nc`) is skipped.
template <typename T>
Scan<T> scan_whitespace(const uint8_t* data, size_t size) {
  Scan<T> scan;
  size_t n = 0;
  while (n < size && is_space(data[n]))
    ++n;
  scan.status = ScanStatus::kSkip;
  scan.consumed = n;
  return scan;
}

}  // namespace

std::string base64_encode(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  const auto byte = [&](size_t k) { return static_cast<uint32_t>(static_cast<uint8_t>(bytes[k])); };
  for (; i + 3 <= bytes.size(); i += 3) {
    const uint32_t v = byte(i) << 16 | byte(i + 1) << 8 | byte(i + 2);
    for (int shift = 18; shift >= 0; shift -= 6)
      out += kAlphabet[(v >> shift) & 63];
  }
  const size_t left = bytes.size() - i;
  if (left > 0) {
    const uint32_t v = byte(i) << 16 | (left == 2 ? byte(i + 1) << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += left == 2 ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string encode_preview_json(const PreviewFrame& f) {
  std::string out;
  out.reserve(256 + (f.left_jpeg.size() + f.right_jpeg.size()) * 4 / 3);
  out = "{";
  json_key(out, "type");
  json_string(out, "frame");
  json_key(out, "seq");
  json_uint(out, f.sequence);
  json_key(out, "t_capture_ns");
  json_int(out, f.capture_ns);
  json_key(out, "width");
  json_int(out, f.width);
  json_key(out, "height");
  json_int(out, f.height);
  json_key(out, "left_jpeg");
  out += '"' + base64_encode(f.left_jpeg) + '"';
  json_key(out, "right_jpeg");
  out += '"' + base64_encode(f.right_jpeg) + '"';
  // [[left eye's J points], [right eye's]]; a point is [u, v] or null (no 2D estimate).
  json_key(out, "joints_2d");
  out += '[';
  constexpr size_t kJoints = unrealego::kNumJoints;
  for (size_t eye = 0; eye < 2; ++eye) {
    if (eye > 0) out += ',';
    out += '[';
    for (size_t j = 0; j < kJoints; ++j) {
      if (j > 0) out += ',';
      const float u = f.joints_2d_px[(eye * kJoints + j) * 2];
      const float v = f.joints_2d_px[(eye * kJoints + j) * 2 + 1];
      if (!std::isfinite(u) || !std::isfinite(v)) {
        out += "null";
        continue;
      }
      out += '[';
      json_number(out, u);
      out += ',';
      json_number(out, v);
      out += ']';
    }
    out += ']';
  }
  out += "]}";
  return out;
}

const char* format_name(Format format) {
  return format == Format::kBinary ? "binary" : "json";
}

const char* error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::kClientLimit:
      return "client_limit";
    case ErrorCode::kBadMessage:
      return "bad_message";
    case ErrorCode::kShuttingDown:
      return "shutting_down";
    case ErrorCode::kUnknown:
      break;
  }
  return "unknown";
}

bool HelloMessage::operator==(const HelloMessage& o) const {
  if (limbs.size() != o.limbs.size()) return false;
  for (size_t i = 0; i < limbs.size(); ++i) {
    if (limbs[i].parent != o.limbs[i].parent || limbs[i].child != o.limbs[i].child) return false;
  }
  return protocol_version == o.protocol_version && revision == o.revision && server == o.server &&
         skeleton == o.skeleton && joint_names == o.joint_names && parents == o.parents &&
         units == o.units && frame == o.frame && clock == o.clock;
}

HelloMessage make_hello(const Skeleton& skeleton, std::string server) {
  HelloMessage m;
  m.server = std::move(server);
  m.skeleton = skeleton.name();
  for (const Skeleton::Joint& joint : skeleton.joints()) {
    m.joint_names.push_back(joint.name);
    m.parents.push_back(joint.parent);
  }
  m.limbs = skeleton.limbs();
  m.units = "m";
  m.frame =
      "joints: metres, relative to the pelvis, in the orientation of the left camera; OpenCV "
      "camera axes (x right, y down, z forward); limb_directions: unnormalised parent-to-child "
      "directions in the same axes, in the order of 'limbs'";
  m.clock =
      "CLOCK_MONOTONIC nanoseconds of the daemon's host (capture timestamps of the left camera)";
  return m;
}

MessageType message_type(const ServerMessage& message) {
  switch (message.index()) {
    case 0:
      return MessageType::kHello;
    case 1:
      return MessageType::kPose;
    case 2:
      return MessageType::kStatus;
    case 3:
      return MessageType::kPong;
    default:
      return MessageType::kError;
  }
}

std::string encode_binary(const ServerMessage& message) {
  if (const auto* m = std::get_if<HelloMessage>(&message)) return encode_hello_binary(*m);
  if (const auto* m = std::get_if<PoseFrame>(&message)) return encode_pose_binary(*m);
  if (const auto* m = std::get_if<PipelineStatus>(&message)) return encode_status_binary(*m);
  if (const auto* m = std::get_if<PongMessage>(&message)) {
    return frame(MessageType::kPong, [&](ByteWriter& w) {
      w.u64(m->token);
      w.i64(m->server_time_ns);
    });
  }
  const auto& e = std::get<ErrorMessage>(message);
  return frame(MessageType::kError, [&](ByteWriter& w) {
    w.u16(static_cast<uint16_t>(e.code));
    w.str(e.message);
  });
}

std::string encode_json(const ServerMessage& message) {
  if (const auto* m = std::get_if<HelloMessage>(&message)) return encode_hello_json(*m);
  if (const auto* m = std::get_if<PoseFrame>(&message)) return encode_pose_json(*m);
  if (const auto* m = std::get_if<PipelineStatus>(&message)) return encode_status_json(*m);
  std::string out = "{";
  if (const auto* m = std::get_if<PongMessage>(&message)) {
    json_key(out, "type");
    json_string(out, "pong");
    json_key(out, "token");
    json_uint(out, m->token);
    json_key(out, "time_ns");
    json_int(out, m->server_time_ns);
  } else {
    const auto& e = std::get<ErrorMessage>(message);
    json_key(out, "type");
    json_string(out, "error");
    json_key(out, "code");
    json_string(out, error_code_name(e.code));
    json_key(out, "message");
    json_string(out, e.message);
  }
  out += "}\n";
  return out;
}

std::string encode(const ServerMessage& message, Format format) {
  return format == Format::kBinary ? encode_binary(message) : encode_json(message);
}

std::string encode_binary(const ClientMessage& message) {
  if (const auto* m = std::get_if<SubscribeMessage>(&message)) {
    return frame(MessageType::kSubscribe, [&](ByteWriter& w) {
      w.u8(m->format ? static_cast<uint8_t>(*m->format) : 0);
      w.u8(m->status ? (*m->status ? 1 : 2) : 0);
      w.u8(m->frames ? (*m->frames ? 1 : 2) : 0);
      w.u8(0);
      w.f32(m->max_rate_hz ? *m->max_rate_hz : -1.0f);
    });
  }
  const auto& ping = std::get<PingMessage>(message);
  return frame(MessageType::kPing, [&](ByteWriter& w) { w.u64(ping.token); });
}

std::string encode_json(const ClientMessage& message) {
  std::string out = "{";
  if (const auto* m = std::get_if<SubscribeMessage>(&message)) {
    json_key(out, "type");
    json_string(out, "subscribe");
    if (m->format) {
      json_key(out, "format");
      json_string(out, format_name(*m->format));
    }
    if (m->max_rate_hz) {
      json_key(out, "max_rate_hz");
      json_number(out, *m->max_rate_hz);
    }
    if (m->status) {
      json_key(out, "status");
      out += *m->status ? "true" : "false";
    }
    if (m->frames) {
      json_key(out, "frames");
      out += *m->frames ? "true" : "false";
    }
  } else {
    json_key(out, "type");
    json_string(out, "ping");
    json_key(out, "token");
    json_uint(out, std::get<PingMessage>(message).token);
  }
  out += "}\n";
  return out;
}

Result<ServerMessage> decode_server_binary(std::string_view bytes) {
  const Scan<ServerMessage> scan = scan_server_stream(as_bytes(bytes), bytes.size());
  switch (scan.status) {
    case ScanStatus::kMessage:
      if (scan.consumed != bytes.size()) {
        return Result<ServerMessage>::failure("bytes after the end of the message");
      }
      return *scan.message;
    case ScanStatus::kError:
      return Result<ServerMessage>::failure(scan.error);
    case ScanStatus::kIgnored:
      return Result<ServerMessage>::failure("unknown message type");
    default:
      return Result<ServerMessage>::failure("incomplete message");
  }
}

Result<ServerMessage> decode_server_json(std::string_view text) {
  const Json j = parse_json(trim(text));
  if (j.is_discarded()) return Result<ServerMessage>::failure("not valid JSON");
  auto decoded = decode_server_json_object(j);
  if (!decoded) return Result<ServerMessage>::failure("unknown message type");
  return std::move(*decoded);
}

Scan<ClientMessage> scan_client_stream(const uint8_t* data, size_t size) {
  Scan<ClientMessage> scan;
  if (size == 0) return scan;
  if (is_space(data[0])) return scan_whitespace<ClientMessage>(data, size);
  if (data[0] == '{') {
    const size_t window = std::min(size, kMaxClientJsonBytes + 1);
    const void* newline = std::memchr(data, '\n', window);
    if (newline == nullptr) {
      if (size > kMaxClientJsonBytes) {
        return scan_error<ClientMessage>(
            fmt::format("JSON line longer than {} bytes", kMaxClientJsonBytes));
      }
      return scan;  // need more
    }
    const auto length = static_cast<size_t>(static_cast<const uint8_t*>(newline) - data);
    scan = parse_client_json(trim(std::string_view(reinterpret_cast<const char*>(data), length)));
    scan.consumed = length + 1;
    return scan;
  }
  if (!magic_prefix_ok(data, size)) {
    return scan_error<ClientMessage>(
        fmt::format("neither a binary message (magic E3DP) nor a JSON line; starts with {}",
                    hex_prefix(data, size)));
  }
  if (size < kHeaderBytes) return scan;
  const Header h = read_header(data);
  if (h.version != kProtocolVersion) {
    return scan_error<ClientMessage>(
        fmt::format("protocol version {}, this server speaks {}", h.version, kProtocolVersion));
  }
  if (h.length > kMaxClientPayloadBytes) {
    return scan_error<ClientMessage>(
        fmt::format("payload of {} bytes, the limit is {}", h.length, kMaxClientPayloadBytes));
  }
  if (size - kHeaderBytes < h.length) return scan;
  scan = parse_client_payload(h.type, data + kHeaderBytes, h.length);
  scan.consumed = kHeaderBytes + h.length;
  return scan;
}

Scan<ClientMessage> parse_client_message(std::string_view bytes) {
  const std::string_view text = trim(bytes);
  if (text.empty()) return scan_error<ClientMessage>("empty message");
  if (text.front() == '{') {
    if (text.size() > kMaxClientJsonBytes) {
      return scan_error<ClientMessage>(
          fmt::format("JSON message longer than {} bytes", kMaxClientJsonBytes));
    }
    Scan<ClientMessage> scan = parse_client_json(text);
    scan.consumed = bytes.size();
    return scan;
  }
  // A binary message is taken as it is: its payload may end in bytes that look like spaces.
  Scan<ClientMessage> scan = scan_client_stream(as_bytes(bytes), bytes.size());
  if (scan.status == ScanStatus::kNeedMore) return scan_error<ClientMessage>("truncated message");
  if (scan.status == ScanStatus::kSkip)
    return scan_error<ClientMessage>("leading whitespace before a binary message");
  if (scan.status == ScanStatus::kError) return scan;
  if (scan.consumed != bytes.size()) {
    return scan_error<ClientMessage>("bytes after the end of the message");
  }
  scan.consumed = bytes.size();
  return scan;
}

Scan<ServerMessage> scan_server_stream(const uint8_t* data, size_t size) {
  Scan<ServerMessage> scan;
  if (size == 0) return scan;
  if (is_space(data[0])) return scan_whitespace<ServerMessage>(data, size);
  if (data[0] == '{') {
    const size_t window = std::min(size, kMaxServerPayloadBytes + 1);
    const void* newline = std::memchr(data, '\n', window);
    if (newline == nullptr) {
      if (size > kMaxServerPayloadBytes) return scan_error<ServerMessage>("JSON line too long");
      return scan;
    }
    const auto length = static_cast<size_t>(static_cast<const uint8_t*>(newline) - data);
    const Json j = parse_json(std::string_view(reinterpret_cast<const char*>(data), length));
    if (j.is_discarded()) return scan_error<ServerMessage>("not valid JSON");
    auto decoded = decode_server_json_object(j);
    if (!decoded) return scan_ignored<ServerMessage>(length + 1);
    if (!decoded->ok()) return scan_error<ServerMessage>(decoded->error());
    return scan_message<ServerMessage>(std::move(decoded->value()), length + 1);
  }
  if (!magic_prefix_ok(data, size)) {
    return scan_error<ServerMessage>(fmt::format(
        "neither a binary message nor a JSON line; starts with {}", hex_prefix(data, size)));
  }
  if (size < kHeaderBytes) return scan;
  const Header h = read_header(data);
  if (h.version != kProtocolVersion) {
    return scan_error<ServerMessage>(
        fmt::format("protocol version {}, this reader speaks {}", h.version, kProtocolVersion));
  }
  if (h.length > kMaxServerPayloadBytes) {
    return scan_error<ServerMessage>(
        fmt::format("payload of {} bytes is over the limit", h.length));
  }
  if (size - kHeaderBytes < h.length) return scan;
  auto decoded = decode_server_payload(h.type, data + kHeaderBytes, h.length);
  if (!decoded) return scan_ignored<ServerMessage>(kHeaderBytes + h.length);
  if (!decoded->ok()) return scan_error<ServerMessage>(decoded->error());
  return scan_message<ServerMessage>(std::move(decoded->value()), kHeaderBytes + h.length);
}

}  // namespace ego3dpose::publish
