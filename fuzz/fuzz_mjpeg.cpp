// Fuzz target: MJPEG frames from a UVC camera, decoded by capture::MjpegDecoder (and the DHT
// helpers it uses).
//
// Input: one byte choosing the frame size the capture expects (kSizes), then the JPEG bytes as
// the camera sent them. One decoder is reused across inputs, as a capture thread reuses its
// own. Expected outcome for bad input: kCorrupt or kWrongSize; never a crash, UB or a leak.

#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/capture/mjpeg.hpp>

#include "fuzz_support.hpp"

namespace {

struct Size {
  int width, height;
};
// The sizes of the committed seeds (make_seeds.cpp) plus a common camera mode.
constexpr Size kSizes[] = {{64, 48}, {32, 32}, {16, 8}, {640, 480}};

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using ego3dpose::capture::MjpegStatus;
  if (size < 1) return 0;
  static ego3dpose::capture::MjpegDecoder decoder;
  static std::vector<uint8_t> stripped;
  const Size expected = kSizes[data[0] % (sizeof(kSizes) / sizeof(kSizes[0]))];
  const uint8_t* jpeg = data + 1;
  const size_t jpeg_size = size - 1;

  cv::Mat out(expected.height, expected.width, CV_8UC3);
  std::string error;
  const MjpegStatus status = decoder.decode(jpeg, jpeg_size, out, &error);
  if (status == MjpegStatus::kOk &&
      (out.rows != expected.height || out.cols != expected.width || out.type() != CV_8UC3)) {
    std::abort();  // the decoder must fill the caller's frame, not reshape it
  }

  (void)ego3dpose::capture::jpeg_has_huffman_tables(jpeg, jpeg_size);
  // The stripped copy is never longer than the input (strip_huffman_tables' contract).
  stripped.assign(jpeg_size + 1, 0);  // never empty: strip writes through data()
  const size_t n = ego3dpose::capture::strip_huffman_tables(jpeg, jpeg_size, stripped.data());
  if (n > jpeg_size) std::abort();
  if (n > 0) (void)decoder.decode(stripped.data(), n, out, &error);
  return 0;
}
