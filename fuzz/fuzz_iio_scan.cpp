// Fuzz target: the IIO buffer's scan format (capture/iio.hpp, issue 35): the scan elements' `_type`
// attributes as a kernel driver writes them, and the bytes read() hands out.
//
// Input: lines "NAME INDEX TYPE" (e.g. "accel_x 0 le:s16/16>>0"), an empty line, then the bytes
// of the buffer. Expected outcome for bad input: parse_iio_scan_type / make_iio_scan_layout say
// no with an error. A layout that is made keeps every element inside the scan, aligned to its
// size; decoding consumes whole scans only, and every value fits its element's bits.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/capture/iio.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ego3dpose::capture;
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const size_t split = input.find("\n\n");
  const std::string header(input.substr(0, split));
  const std::string_view payload =
      split == std::string_view::npos ? std::string_view() : input.substr(split + 2);

  std::vector<IioScanElement> elements;
  std::istringstream lines(header);
  std::string line;
  while (std::getline(lines, line) && elements.size() < 32) {
    std::istringstream fields(line);
    IioScanElement element;
    std::string type_text;
    if (!(fields >> element.name >> element.index >> type_text)) continue;
    std::string error;
    const auto type = parse_iio_scan_type(type_text, &error);
    if (!type) {
      if (error.empty()) std::abort();
      continue;
    }
    if (type->bits < 1 || type->bits + type->shift > type->storage_bits) std::abort();
    element.type = *type;
    elements.push_back(element);
  }
  std::string error;
  const auto layout = make_iio_scan_layout(elements, &error);
  if (!layout) {
    if (error.empty()) std::abort();
    return 0;
  }
  for (const IioScanElement& e : layout->elements) {
    const size_t align = static_cast<size_t>(e.type.storage_bits / 8);
    if (e.offset % align != 0) std::abort();
    if (e.offset + static_cast<size_t>(e.type.storage_bytes()) > layout->scan_bytes) std::abort();
  }
  for (const IioScanElement& e : layout->elements) {
    if (payload.size() < e.offset + static_cast<size_t>(e.type.storage_bytes())) break;
    const int64_t value =
        decode_iio_element(e.type, reinterpret_cast<const uint8_t*>(payload.data()) + e.offset);
    if (e.type.bits < 64) {
      const int64_t span = int64_t{1} << (e.type.bits - (e.type.is_signed ? 1 : 0));
      if (e.type.is_signed ? (value < -span || value >= span) : (value < 0 || value >= span))
        std::abort();
    }
  }
  std::vector<IioScan> scans;
  const size_t used = decode_iio_scans(
      *layout, {}, reinterpret_cast<const uint8_t*>(payload.data()), payload.size(), scans);
  if (used > payload.size()) std::abort();
  if (layout->scan_bytes > 0 &&
      (used % layout->scan_bytes != 0 || scans.size() != used / layout->scan_bytes ||
       payload.size() - used >= layout->scan_bytes))
    std::abort();
  for (const IioScan& scan : scans) {
    if (!scan.accel_m_s2.allFinite() || !scan.gyro_rad_s.allFinite()) std::abort();
  }
  return 0;
}
