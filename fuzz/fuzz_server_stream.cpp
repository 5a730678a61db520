// Fuzz target: what a client reads from the server (publish::scan_server_stream, as
// publish::PoseClient frames it, and the one-message decoders decode_server_binary/json).
//
// Input: the byte stream. Checks, besides no crash/UB/leak: every step makes progress within
// the bytes given; a decoded message re-encodes (binary) to bytes that decode to the same bytes
// again; the JSON encoder accepts whatever the decoders produced.

#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/publish/wire.hpp>

#include "fuzz_support.hpp"

namespace {

using namespace ego3dpose::publish;

void check_round_trip(const ServerMessage& message) {
  const std::string binary = encode_binary(message);
  const Result<ServerMessage> again = decode_server_binary(binary);
  if (!again.ok()) std::abort();
  if (encode_binary(again.value()) != binary) std::abort();
  (void)encode_json(message);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  size_t offset = 0;
  while (offset < size) {
    const size_t left = size - offset;
    const Scan<ServerMessage> scan = scan_server_stream(data + offset, left);
    if (scan.status == ScanStatus::kNeedMore) {
      if (left > kHeaderBytes + kMaxServerPayloadBytes) std::abort();
      break;
    }
    if (scan.status == ScanStatus::kError) {
      if (scan.error.empty()) std::abort();
      break;
    }
    if (scan.consumed == 0 || scan.consumed > left) std::abort();
    if (scan.status == ScanStatus::kMessage) {
      if (!scan.message) std::abort();
      check_round_trip(*scan.message);
    }
    offset += scan.consumed;
  }

  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const Result<ServerMessage> binary = decode_server_binary(bytes);
  if (binary.ok()) check_round_trip(binary.value());
  const Result<ServerMessage> json = decode_server_json(bytes);
  if (json.ok()) check_round_trip(json.value());
  return 0;
}
