// Fuzz target: one client -> server message of the publish protocol as a WebSocket message
// carries it (publish::parse_client_message: a binary frame or a JSON object).
//
// Input: the message bytes. Expected outcome for bad input: ScanStatus::kError with a reason.
// A message that parses must be whole (consumed = size) and must survive both encoders: what
// encode_binary / encode_json make of it parses back to the same message.

#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include <ego3dpose/publish/wire.hpp>

#include "fuzz_support.hpp"

namespace {

using namespace ego3dpose::publish;

void expect_same(const ClientMessage& message, const std::string& encoded) {
  const Scan<ClientMessage> again = parse_client_message(encoded);
  if (again.status != ScanStatus::kMessage || !again.message || !(*again.message == message)) {
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const Scan<ClientMessage> scan = parse_client_message(bytes);
  switch (scan.status) {
    case ScanStatus::kNeedMore:
    case ScanStatus::kSkip:
      std::abort();  // a WebSocket message is whole: parse_client_message never asks for more
    case ScanStatus::kError:
      if (scan.error.empty()) std::abort();  // the reason goes to the client and the log
      return 0;
    case ScanStatus::kIgnored:
      if (scan.consumed != size) std::abort();
      return 0;
    case ScanStatus::kMessage:
      break;
  }
  if (scan.consumed != size || !scan.message) std::abort();
  expect_same(*scan.message, encode_binary(*scan.message));
  expect_same(*scan.message, encode_json(*scan.message));
  return 0;
}
