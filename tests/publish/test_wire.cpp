#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/publish/wire.hpp>

namespace ego3dpose::publish {
namespace {

PoseFrame sample_pose(uint64_t seq) {
  PoseFrame p;
  p.sequence = seq;
  p.times.capture_ns = 1'000'000'000'123 + static_cast<int64_t>(seq) * 33'333'333;
  p.times.dequeued_ns = p.times.capture_ns + 1'000'001;
  p.times.preprocessed_ns = p.times.capture_ns + 2'000'003;
  p.times.inferred_ns = p.times.capture_ns + 20'000'007;
  p.times.published_ns = p.times.capture_ns + 20'500'011;
  for (size_t i = 0; i < p.joints_m.size(); ++i) {
    p.joints_m[i] = static_cast<float>(seq) * 0.001f + static_cast<float>(i) * -0.0371f + 0.1f;
  }
  for (size_t i = 0; i < p.limb_directions.size(); ++i) {
    p.limb_directions[i] = 1.0f / (static_cast<float>(i) + 3.0f) - 0.2f;
  }
  p.valid = seq % 3 != 0;
  p.confidence = 0.8125f - static_cast<float>(seq % 7) * 0.01f;
  for (size_t j = 0; j < p.joint_confidence.size(); ++j) {
    p.joint_confidence[j] = 0.5f + static_cast<float>(j) * 0.03125f;
    p.joint_error_mm[j] = 12.5f + static_cast<float>(j + seq) * 7.25f;
  }
  p.down_joints = {0.0f, 0.6f, 0.8f};
  return p;
}

// Equal, or both NaN, in every entry.
template <size_t N>
bool same_values(const std::array<float, N>& a, const std::array<float, N>& b) {
  for (size_t i = 0; i < N; ++i) {
    if (!(a[i] == b[i] || (std::isnan(a[i]) && std::isnan(b[i])))) return false;
  }
  return true;
}

bool same_pose(const PoseFrame& a, const PoseFrame& b) {
  return a.sequence == b.sequence && a.times.capture_ns == b.times.capture_ns &&
         a.times.dequeued_ns == b.times.dequeued_ns &&
         a.times.preprocessed_ns == b.times.preprocessed_ns &&
         a.times.inferred_ns == b.times.inferred_ns &&
         a.times.published_ns == b.times.published_ns && a.valid == b.valid &&
         a.confidence == b.confidence && a.joints_m == b.joints_m &&
         a.limb_directions == b.limb_directions &&
         same_values(a.joint_confidence, b.joint_confidence) &&
         same_values(a.joint_error_mm, b.joint_error_mm) &&
         same_values(a.down_joints, b.down_joints);
}

PipelineStatus sample_status() {
  PipelineStatus s;
  s.time_ns = 987'654'321'000;
  s.state = "running";
  s.source = "replay /data/seq \"01\"\tx";  // quotes and a tab must survive JSON escaping
  s.frames_in_per_s = 30.015;
  s.frames_out_per_s = 29.5;
  s.latency_p50_ms = 21.25;
  s.latency_p99_ms = 40.125;
  s.drops = {{"stale", 12}, {"corrupt", 1}, {"unpaired", 0}};
  s.clients = 3;
  s.connections = {{"refused", 2}, {"stalled", 1}};
  s.imu = {{"connected", 1}, {"poses_without_down", 4}, {"samples", 12000}};
  return s;
}

bool same_status(const PipelineStatus& a, const PipelineStatus& b) {
  return a.time_ns == b.time_ns && a.state == b.state && a.source == b.source &&
         a.frames_in_per_s == b.frames_in_per_s && a.frames_out_per_s == b.frames_out_per_s &&
         a.latency_p50_ms == b.latency_p50_ms && a.latency_p99_ms == b.latency_p99_ms &&
         a.drops == b.drops && a.clients == b.clients && a.connections == b.connections &&
         a.imu == b.imu;
}

std::vector<ServerMessage> every_server_message() {
  PipelineStatus without_counters = sample_status();  // as a server before issue 38 sent it
  without_counters.connections.clear();
  without_counters.imu.clear();
  PipelineStatus without_imu = sample_status();  // a daemon without an IMU
  without_imu.imu.clear();
  return {make_hello(unrealego_skeleton(), "ego3dpose test"),
          sample_pose(7),
          sample_status(),
          without_counters,
          without_imu,
          PongMessage{0xfedcba9876543210ull, 123'456'789},
          ErrorMessage{ErrorCode::kClientLimit, "client limit of 2 reached"}};
}

bool same_server_message(const ServerMessage& a, const ServerMessage& b) {
  if (a.index() != b.index()) return false;
  if (const auto* h = std::get_if<HelloMessage>(&a)) return *h == std::get<HelloMessage>(b);
  if (const auto* p = std::get_if<PoseFrame>(&a)) return same_pose(*p, std::get<PoseFrame>(b));
  if (const auto* s = std::get_if<PipelineStatus>(&a)) {
    return same_status(*s, std::get<PipelineStatus>(b));
  }
  if (const auto* p = std::get_if<PongMessage>(&a)) return *p == std::get<PongMessage>(b);
  return std::get<ErrorMessage>(a) == std::get<ErrorMessage>(b);
}

const uint8_t* bytes_of(const std::string& s) {
  return reinterpret_cast<const uint8_t*>(s.data());
}

uint32_t read_u32(const std::string& s, size_t at) {
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i)
    v |= static_cast<uint32_t>(static_cast<uint8_t>(s[at + i])) << (8 * i);
  return v;
}

float read_f32(const std::string& s, size_t at) {
  const uint32_t bits = read_u32(s, at);
  float v = 0.0f;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

TEST(Wire, EveryServerMessageRoundTripsInBothEncodings) {
  for (const ServerMessage& message : every_server_message()) {
    const auto binary = decode_server_binary(encode_binary(message));
    ASSERT_TRUE(binary.ok()) << binary.error();
    EXPECT_TRUE(same_server_message(message, binary.value())) << "binary, type " << message.index();
    const std::string line = encode_json(message);
    ASSERT_EQ(line.back(), '\n');
    EXPECT_EQ(line.find('\n'), line.size() - 1) << "one line per message";
    const auto json = decode_server_json(line);
    ASSERT_TRUE(json.ok()) << json.error() << "\n" << line;
    EXPECT_TRUE(same_server_message(message, json.value())) << line;
  }
}

TEST(Wire, PosesWithManyValuesRoundTripExactlyThroughJson) {
  // Floats are printed in their shortest round-tripping form; check a spread of magnitudes.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> metres(-2.5f, 2.5f);
  for (uint64_t seq = 0; seq < 200; ++seq) {
    PoseFrame p = sample_pose(seq);
    for (float& v : p.joints_m)
      v = metres(rng) * (seq % 2 == 0 ? 1.0f : 1e-4f);
    const auto decoded = decode_server_json(encode_json(p));
    ASSERT_TRUE(decoded.ok()) << decoded.error();
    ASSERT_TRUE(same_pose(p, std::get<PoseFrame>(decoded.value()))) << seq;
  }
}

TEST(Wire, BinaryHeaderAndPoseLayoutAreAsDocumented) {
  const PoseFrame pose = sample_pose(42);
  const std::string bytes = encode_binary(pose);
  ASSERT_EQ(bytes.size(), kHeaderBytes + 556u);  // docs/protocol.md "pose"
  EXPECT_EQ(bytes.substr(0, 4), "E3DP");
  EXPECT_EQ(static_cast<uint8_t>(bytes[4]), kProtocolVersion);
  EXPECT_EQ(static_cast<uint8_t>(bytes[5]), 0);
  EXPECT_EQ(static_cast<uint8_t>(bytes[6]), static_cast<uint8_t>(MessageType::kPose));
  EXPECT_EQ(read_u32(bytes, 8), 556u);
  EXPECT_EQ(read_u32(bytes, 12), 42u);  // sequence, low word
  EXPECT_EQ(read_f32(bytes, 12 + 48), pose.confidence);
  EXPECT_EQ(static_cast<uint8_t>(bytes[12 + 52]), 0);   // valid: sample_pose(42) is not
  EXPECT_EQ(static_cast<uint8_t>(bytes[12 + 53]), 16);  // joints
  EXPECT_EQ(static_cast<uint8_t>(bytes[12 + 54]), 14);  // limbs
  EXPECT_EQ(read_f32(bytes, 12 + 56), pose.joints_m[0]);
  EXPECT_EQ(read_f32(bytes, 12 + 56 + 47 * 4), pose.joints_m[47]);
  EXPECT_EQ(read_f32(bytes, 12 + 248), pose.limb_directions[0]);
  EXPECT_EQ(read_f32(bytes, 12 + 412), pose.limb_directions[41]);
  // Appended in revision 1.
  EXPECT_EQ(read_f32(bytes, 12 + 416), pose.joint_confidence[0]);
  EXPECT_EQ(read_f32(bytes, 12 + 476), pose.joint_confidence[15]);
  EXPECT_EQ(read_f32(bytes, 12 + 480), pose.joint_error_mm[0]);
  EXPECT_EQ(read_f32(bytes, 12 + 540), pose.joint_error_mm[15]);
  EXPECT_EQ(read_f32(bytes, 12 + 544), pose.down_joints[0]);
  EXPECT_EQ(read_f32(bytes, 12 + 552), pose.down_joints[2]);
  const std::string hello = encode_binary(make_hello(unrealego_skeleton(), "x"));
  EXPECT_EQ(static_cast<uint8_t>(hello[12 + 6]), kProtocolRevision);
}

TEST(Wire, AServerBeforeRevisionOneIsReadWithTheAppendedFieldsUnknown) {
  // Its binary pose ends after the limb directions, and its hello's revision field is 0.
  std::string old_pose = encode_binary(sample_pose(8)).substr(0, kHeaderBytes + 416);
  old_pose[8] = static_cast<char>(416 & 0xff);
  old_pose[9] = static_cast<char>(416 >> 8);
  const auto binary = decode_server_binary(old_pose);
  ASSERT_TRUE(binary.ok()) << binary.error();
  const PoseFrame& p = std::get<PoseFrame>(binary.value());
  EXPECT_EQ(p.joints_m, sample_pose(8).joints_m);
  EXPECT_TRUE(std::isnan(p.joint_confidence[0]) && std::isnan(p.joint_error_mm[15]) &&
              std::isnan(p.down_joints[1]));
  // Its JSON pose has no such keys, and its hello no revision.
  auto json = nlohmann::json::parse(encode_json(sample_pose(8)));
  json.erase("joint_confidence");
  json.erase("joint_error_mm");
  json.erase("down");
  const auto from_json = decode_server_json(json.dump() + "\n");
  ASSERT_TRUE(from_json.ok()) << from_json.error();
  EXPECT_TRUE(std::isnan(std::get<PoseFrame>(from_json.value()).joint_confidence[3]));
  auto hello = nlohmann::json::parse(encode_json(make_hello(unrealego_skeleton(), "x")));
  hello.erase("revision");
  const auto old_hello = decode_server_json(hello.dump() + "\n");
  ASSERT_TRUE(old_hello.ok()) << old_hello.error();
  EXPECT_EQ(std::get<HelloMessage>(old_hello.value()).revision, 0);
  // A mistyped appended field is still an error.
  json = nlohmann::json::parse(encode_json(sample_pose(8)));
  json["joint_error_mm"] = {1, 2};
  EXPECT_FALSE(decode_server_json(json.dump() + "\n").ok());
}

TEST(Wire, JsonFieldNamesAreAsDocumented) {
  const auto pose = nlohmann::json::parse(encode_json(sample_pose(5)));
  for (const char* key : {"type", "seq", "t_capture_ns", "t_dequeued_ns", "t_preprocessed_ns",
                          "t_inferred_ns", "t_published_ns", "valid", "confidence", "joints",
                          "limb_directions", "joint_confidence", "joint_error_mm", "down"}) {
    EXPECT_TRUE(pose.contains(key)) << key;
  }
  EXPECT_EQ(pose["type"], "pose");
  EXPECT_EQ(pose["joints"].size(), 16u);
  EXPECT_EQ(pose["joints"][0].size(), 3u);
  EXPECT_EQ(pose["limb_directions"].size(), 14u);
  const auto hello = nlohmann::json::parse(encode_json(make_hello(unrealego_skeleton(), "x")));
  EXPECT_EQ(hello["type"], "hello");
  EXPECT_EQ(hello["protocol"], kProtocolVersion);
  EXPECT_EQ(hello["revision"], kProtocolRevision);
  EXPECT_EQ(hello["units"], "m");
  EXPECT_EQ(hello["joints"][0]["name"], "head");
  EXPECT_EQ(hello["joints"][2]["parent"], 1);
  EXPECT_EQ(hello["limbs"].size(), 14u);
}

TEST(Wire, NonFiniteValuesBecomeNullInJsonAndNanWhenRead) {
  PoseFrame p = sample_pose(1);
  p.joints_m[4] = std::numeric_limits<float>::quiet_NaN();
  p.joints_m[5] = std::numeric_limits<float>::infinity();
  const std::string line = encode_json(p);
  EXPECT_NE(line.find("null"), std::string::npos);
  EXPECT_FALSE(nlohmann::json::parse(line, nullptr, false).is_discarded()) << "valid JSON";
  const auto decoded = decode_server_json(line);
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  EXPECT_TRUE(std::isnan(std::get<PoseFrame>(decoded.value()).joints_m[4]));
  EXPECT_TRUE(std::isnan(std::get<PoseFrame>(decoded.value()).joints_m[5]));
}

TEST(Wire, ClientMessagesRoundTripInBothEncodings) {
  const std::vector<ClientMessage> messages = {
      SubscribeMessage{Format::kJson, 15.5f, false, true},
      SubscribeMessage{Format::kBinary, 0.0f, true, false},
      SubscribeMessage{std::nullopt, std::nullopt, std::nullopt, std::nullopt}, PingMessage{0},
      PingMessage{0x0a0a0a0a0a0a0a0aull}};  // payload of newline bytes: must not be trimmed
  for (const ClientMessage& message : messages) {
    for (const std::string& bytes : {encode_binary(message), encode_json(message)}) {
      const Scan<ClientMessage> whole = parse_client_message(bytes);
      ASSERT_EQ(whole.status, ScanStatus::kMessage) << whole.error << " " << bytes;
      EXPECT_TRUE(*whole.message == message) << bytes;
      const Scan<ClientMessage> streamed = scan_client_stream(bytes_of(bytes), bytes.size());
      ASSERT_EQ(streamed.status, ScanStatus::kMessage) << streamed.error;
      EXPECT_EQ(streamed.consumed, bytes.size());
      EXPECT_TRUE(*streamed.message == message);
    }
  }
}

TEST(Wire, ClientStreamIsFramedIncrementallyAtEveryByteBoundary) {
  // Mixed encodings, with blank lines and CRLF (nc, telnet) between messages.
  const std::string stream =
      encode_binary(ClientMessage{PingMessage{1}}) + "\r\n" +
      encode_json(ClientMessage{SubscribeMessage{Format::kJson, 5.0f, {}, {}}}) + "\n" +
      encode_binary(ClientMessage{SubscribeMessage{{}, {}, false, {}}}) +
      "{\"type\":\"ping\",\"token\":9}\r\n" + "{\"type\":\"future_message\",\"x\":1}\n" +
      encode_json(ClientMessage{PingMessage{2}});
  for (size_t split = 0; split <= stream.size(); ++split) {
    // Deliver the first `split` bytes, then the rest, as a socket might.
    std::string buffer;
    std::vector<ClientMessage> got;
    size_t ignored = 0;
    for (const std::string& part : {stream.substr(0, split), stream.substr(split)}) {
      buffer += part;
      for (;;) {
        const auto scan = scan_client_stream(bytes_of(buffer), buffer.size());
        ASSERT_NE(scan.status, ScanStatus::kError) << scan.error << " at split " << split;
        if (scan.status == ScanStatus::kNeedMore) break;
        ASSERT_GT(scan.consumed, 0u);
        ASSERT_LE(scan.consumed, buffer.size());
        if (scan.status == ScanStatus::kMessage) got.push_back(*scan.message);
        if (scan.status == ScanStatus::kIgnored) ++ignored;
        buffer.erase(0, scan.consumed);
      }
    }
    ASSERT_EQ(got.size(), 5u) << "split " << split;
    EXPECT_TRUE(got[0] == ClientMessage{PingMessage{1}});
    EXPECT_TRUE((got[1] == ClientMessage{SubscribeMessage{Format::kJson, 5.0f, {}, {}}}));
    EXPECT_TRUE((got[2] == ClientMessage{SubscribeMessage{{}, {}, false, {}}}));
    EXPECT_TRUE(got[3] == ClientMessage{PingMessage{9}});
    EXPECT_TRUE(got[4] == ClientMessage{PingMessage{2}});
    EXPECT_EQ(ignored, 1u) << "unknown JSON type is skipped, not an error";
  }
}

Scan<ClientMessage> scan_text(const std::string& s) {
  return scan_client_stream(bytes_of(s), s.size());
}

TEST(Wire, GarbageIsRejectedWithAReasonAsSoonAsItIsRecognisable) {
  // Not our magic: rejected from the first byte, without waiting for a header.
  EXPECT_EQ(scan_text("G").status, ScanStatus::kError);
  EXPECT_NE(scan_text("GET / HTTP/1.1\r\n").error.find("neither"), std::string::npos);
  EXPECT_EQ(scan_text("E3").status, ScanStatus::kNeedMore);
  EXPECT_EQ(scan_text("E3DX").status, ScanStatus::kError);

  std::string wrong_version = encode_binary(ClientMessage{PingMessage{1}});
  wrong_version[4] = 2;
  EXPECT_NE(scan_text(wrong_version).error.find("version 2"), std::string::npos);

  std::string huge = encode_binary(ClientMessage{PingMessage{1}});
  huge[8] = '\xff';
  huge[9] = '\xff';  // 65535-byte payload: refused from the header alone
  EXPECT_NE(scan_text(huge.substr(0, kHeaderBytes)).error.find("limit"), std::string::npos);

  std::string short_ping = encode_binary(ClientMessage{PingMessage{1}});
  short_ping[8] = 4;  // a 4-byte ping payload
  EXPECT_NE(scan_text(short_ping.substr(0, kHeaderBytes + 4)).error.find("truncated"),
            std::string::npos);

  EXPECT_EQ(scan_text("{" + std::string(kMaxClientJsonBytes, ' ')).status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{" + std::string(kMaxClientJsonBytes - 10, ' ')).status,
            ScanStatus::kNeedMore);
  EXPECT_EQ(scan_text("{not json}\n").error, "not valid JSON");
  // A NUL ends nlohmann's input: what follows it must not be ignored.
  EXPECT_EQ(scan_text(std::string("{\"type\":\"ping\",\"token\":1}\0x\n", 28)).error,
            "not valid JSON");
  EXPECT_EQ(parse_client_message(std::string("{\"type\":\"ping\",\"token\":1}\0", 26)).error,
            "not valid JSON");
  EXPECT_EQ(scan_text("{\"format\":\"json\"}\n").status, ScanStatus::kError);  // no type
  EXPECT_NE(scan_text("{\"type\":\"subscribe\",\"format\":\"xml\"}\n").error.find("binary or json"),
            std::string::npos);
  EXPECT_EQ(scan_text("{\"type\":\"subscribe\",\"max_rate_hz\":-1}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"subscribe\",\"max_rate_hz\":1e9}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"subscribe\",\"max_rate_hz\":\"5\"}\n").status,
            ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"subscribe\",\"status\":1}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"subscribe\",\"frames\":\"yes\"}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"ping\",\"token\":-3}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"ping\",\"token\":1.5}\n").status, ScanStatus::kError);
  EXPECT_EQ(scan_text("{\"type\":\"s\\ud800\"}\n").status, ScanStatus::kError);  // bad UTF-16

  // A binary subscribe with a NaN rate.
  std::string nan_rate = encode_binary(ClientMessage{SubscribeMessage{{}, 1.0f, {}, {}}});
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan_rate[kHeaderBytes + 4], &nan, 4);
  EXPECT_EQ(scan_text(nan_rate).status, ScanStatus::kError);
  // A binary subscribe with a frames flag other than 0 (unchanged), 1 (on) or 2 (off).
  std::string bad_frames = encode_binary(ClientMessage{SubscribeMessage{{}, 1.0f, {}, true}});
  bad_frames[kHeaderBytes + 2] = 3;
  EXPECT_EQ(scan_text(bad_frames).status, ScanStatus::kError);

  // Whole-message parsing (WebSocket) refuses truncation and trailing bytes.
  const std::string ping = encode_binary(ClientMessage{PingMessage{1}});
  EXPECT_EQ(parse_client_message(ping.substr(0, ping.size() - 1)).status, ScanStatus::kError);
  EXPECT_EQ(parse_client_message(ping + "x").status, ScanStatus::kError);
  EXPECT_EQ(parse_client_message("").status, ScanStatus::kError);
  EXPECT_EQ(parse_client_message("{\"type\":\"ping\"} x").status, ScanStatus::kError);
  EXPECT_EQ(parse_client_message("{\"type\":\"later\"}").status, ScanStatus::kIgnored);
}

TEST(Wire, AKeyRepeatedInOneObjectIsABadMessageNotTheLastValueWinning) {
  // Issue 38: nlohmann would keep "subscribe" and no pong would be sent for the ping.
  const Scan<ClientMessage> twice = scan_text("{\"type\":\"ping\",\"type\":\"subscribe\"}\n");
  EXPECT_EQ(twice.status, ScanStatus::kError);
  EXPECT_EQ(twice.error, "the key \"type\" appears twice in one object");
  EXPECT_EQ(parse_client_message("{\"type\":\"subscribe\",\"status\":true,\"status\":false}").error,
            "the key \"status\" appears twice in one object");
  // The same key in two different objects is no repeat; an escaped spelling of it is one.
  EXPECT_EQ(parse_client_message("{\"type\":\"later\",\"a\":{\"type\":1}}").status,
            ScanStatus::kIgnored);
  EXPECT_EQ(parse_client_message("{\"type\":\"ping\",\"t\\u0079pe\":\"ping\"}").status,
            ScanStatus::kError);
  // What is shown of the key is printable.
  EXPECT_EQ(parse_client_message("{\"\\n\":1,\"\\n\":2,\"type\":\"ping\"}").error,
            "the key \"?\" appears twice in one object");
}

TEST(Wire, RandomAndMutatedInputNeverCrashesOrOverreads) {
  // A cheap deterministic stand-in for issue 8's fuzzer; under ASan it also checks bounds.
  std::mt19937 rng(1234);
  std::vector<std::string> seeds;
  for (const ServerMessage& m : every_server_message()) {
    seeds.push_back(encode_binary(m));
    seeds.push_back(encode_json(m));
  }
  seeds.push_back(encode_binary(ClientMessage{SubscribeMessage{Format::kJson, 30.0f, true, true}}));
  seeds.push_back(encode_json(ClientMessage{SubscribeMessage{Format::kJson, 30.0f, true, true}}));
  for (int iteration = 0; iteration < 20000; ++iteration) {
    std::string input = seeds[rng() % seeds.size()];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits && !input.empty(); ++e) {
      switch (rng() % 3) {
        case 0:
          input[rng() % input.size()] = static_cast<char>(rng());
          break;
        case 1:
          input.resize(rng() % input.size());
          break;
        default:
          input.insert(rng() % (input.size() + 1), 1, static_cast<char>(rng()));
          break;
      }
    }
    // Copy into an exactly sized heap buffer so ASan sees any overread.
    std::vector<uint8_t> exact(input.begin(), input.end());
    const auto client = scan_client_stream(exact.data(), exact.size());
    EXPECT_LE(client.consumed, exact.size());
    const auto server = scan_server_stream(exact.data(), exact.size());
    EXPECT_LE(server.consumed, exact.size());
    const std::string_view view(reinterpret_cast<const char*>(exact.data()), exact.size());
    (void)parse_client_message(view);
    (void)decode_server_binary(view);
    (void)decode_server_json(view);
  }
}

TEST(Wire, TruncatedServerMessagesAreErrorsNotCrashes) {
  for (const ServerMessage& message : every_server_message()) {
    const std::string bytes = encode_binary(message);
    for (size_t n = 0; n < bytes.size(); ++n) {
      std::vector<uint8_t> exact(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
      EXPECT_FALSE(
          decode_server_binary(std::string_view(reinterpret_cast<const char*>(exact.data()), n))
              .ok());
      EXPECT_EQ(scan_server_stream(exact.data(), n).status, ScanStatus::kNeedMore) << n;
    }
  }
}

TEST(Wire, UnknownServerMessageTypesAreSkippedForForwardCompatibility) {
  std::string future = encode_binary(ServerMessage{PongMessage{1, 2}});
  future[6] = 99;  // a type a later version might add
  const auto scan = scan_server_stream(bytes_of(future), future.size());
  EXPECT_EQ(scan.status, ScanStatus::kIgnored);
  EXPECT_EQ(scan.consumed, future.size());
  const std::string line = "{\"type\":\"skeleton2d\",\"x\":[1,2]}\n";
  EXPECT_EQ(scan_server_stream(bytes_of(line), line.size()).status, ScanStatus::kIgnored);
  // Extra JSON keys in a known message are ignored too.
  std::string pose = encode_json(sample_pose(3));
  pose.insert(1, "\"added_in_v1_1\":[1,2,3],");
  EXPECT_TRUE(decode_server_json(pose).ok());
}

}  // namespace
}  // namespace ego3dpose::publish
