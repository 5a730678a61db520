#pragma once
// MJPEG frames from UVC cameras, decoded with libjpeg-turbo's TurboJPEG API.
//
// Many UVC cameras send JPEGs without a DHT (Huffman table) segment: the USB Video Payload MJPEG
// spec says the standard tables of ISO 10918-1 K.3 apply then. The decoder inserts those tables
// before decoding such a frame. Truncated or corrupt frames (no SOI/EOI, decoder errors or
// warnings) are rejected so the caller can drop and count them.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace ego3dpose::capture {

enum class MjpegStatus { kOk, kCorrupt, kWrongSize };

// The standard DHT segment (marker FFC4, four tables: DC/AC luminance and chrominance).
const std::vector<uint8_t>& standard_dht_segment();
// True when the JPEG has a DHT segment before its first SOS.
bool jpeg_has_huffman_tables(const uint8_t* data, size_t size);

// Thread contract: thread-bound (owns a TurboJPEG handle and a scratch buffer, both reused).
class MjpegDecoder {
 public:
  MjpegDecoder();
  ~MjpegDecoder();
  MjpegDecoder(const MjpegDecoder&) = delete;
  MjpegDecoder& operator=(const MjpegDecoder&) = delete;

  // Decodes into `out` (CV_8UC3 BGR, already sized: its size is the size the frame must have).
  // `error` gets libjpeg-turbo's message for kCorrupt (no allocation when ok).
  MjpegStatus decode(const uint8_t* data, size_t size, cv::Mat& out, std::string* error = nullptr);

  uint64_t frames_without_huffman() const { return frames_without_huffman_; }

 private:
  void* handle_ = nullptr;
  std::vector<uint8_t> scratch_;  // frame with DHT inserted; grows to the largest frame once
  uint64_t frames_without_huffman_ = 0;
};

// Thread contract: thread-bound.
class MjpegEncoder {
 public:
  MjpegEncoder();
  ~MjpegEncoder();
  MjpegEncoder(const MjpegEncoder&) = delete;
  MjpegEncoder& operator=(const MjpegEncoder&) = delete;

  // Encodes 8-bit BGR as baseline 4:2:2 JPEG (what UVC cameras send) into `out`, which must
  // have room for max_size(width, height) bytes; returns the size, 0 on failure.
  size_t encode(const cv::Mat& bgr, int quality, uint8_t* out, size_t capacity);
  static size_t max_size(int width, int height);

 private:
  void* handle_ = nullptr;
};

// Copies `jpeg` without its DHT segments (what a table-less UVC camera sends); returns the size.
size_t strip_huffman_tables(const uint8_t* jpeg, size_t size, uint8_t* out);

}  // namespace ego3dpose::capture
