// Fuzz target: the client -> server byte stream of a TCP connection (binary frames and JSON
// lines, mixed), framed by publish::scan_client_stream the way the server's session does it.
//
// Input: one byte setting the read size (1..64 bytes per read, like short TCP reads), then the
// stream. Checks, besides no crash/UB/leak:
//  - every step makes progress and never consumes past the bytes it was given;
//  - the bytes buffered while waiting for more stay under the protocol's size limits (a client
//    cannot make the server buffer without bound);
//  - the messages seen do not depend on how the stream was cut into reads.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include <ego3dpose/publish/wire.hpp>

#include "fuzz_support.hpp"

namespace {

using namespace ego3dpose::publish;

constexpr size_t kMaxBuffered =
    std::max(kHeaderBytes + kMaxClientPayloadBytes, kMaxClientJsonBytes);

// What the server does with each step, as text, up to the first error (which closes the
// connection).
std::vector<std::string> frame(const uint8_t* data, size_t size, size_t read_size) {
  std::vector<std::string> events;
  std::vector<uint8_t> pending;
  for (size_t at = 0; at < size; at += read_size) {
    const size_t n = std::min(read_size, size - at);
    pending.insert(pending.end(), data + at, data + at + n);
    size_t offset = 0;
    while (offset < pending.size()) {
      const size_t left = pending.size() - offset;
      const Scan<ClientMessage> scan = scan_client_stream(pending.data() + offset, left);
      if (scan.status == ScanStatus::kNeedMore) {
        if (left > kMaxBuffered) std::abort();
        break;
      }
      if (scan.status == ScanStatus::kError) {
        if (scan.error.empty()) std::abort();
        events.push_back("error");
        return events;
      }
      if (scan.consumed == 0 || scan.consumed > left) std::abort();
      offset += scan.consumed;
      if (scan.status == ScanStatus::kMessage) {
        if (!scan.message) std::abort();
        events.push_back(encode_json(*scan.message));
      } else if (scan.status == ScanStatus::kIgnored) {
        events.push_back("ignored");
      }
    }
    pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(offset));
  }
  return events;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const size_t read_size = (data[0] % 64u) + 1u;
  const std::vector<std::string> chunked = frame(data + 1, size - 1, read_size);
  const std::vector<std::string> whole = frame(data + 1, size - 1, std::max<size_t>(size, 1));
  if (chunked != whole) std::abort();
  return 0;
}
