#include <cstring>
#include <stdexcept>

#include <turbojpeg.h>

#include <ego3dpose/capture/mjpeg.hpp>

namespace ego3dpose::capture {
namespace {

constexpr uint8_t kMarker = 0xFF;
constexpr uint8_t kSoi = 0xD8;
constexpr uint8_t kEoi = 0xD9;
constexpr uint8_t kSos = 0xDA;
constexpr uint8_t kDht = 0xC4;

// ISO 10918-1 K.3.3.1 / K.3.3.2: the code-length counts (BITS) and symbols (HUFFVAL) of the
// standard luminance and chrominance DC and AC tables.
constexpr uint8_t kDcLumaBits[16] = {0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0};
constexpr uint8_t kDcChromaBits[16] = {0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0};
constexpr uint8_t kDcValues[12] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
constexpr uint8_t kAcLumaBits[16] = {0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d};
constexpr uint8_t kAcLumaValues[162] = {
    0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61,
    0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52,
    0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18, 0x19, 0x1a, 0x25,
    0x26, 0x27, 0x28, 0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45,
    0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64,
    0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x83,
    0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99,
    0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6,
    0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3,
    0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe1, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8,
    0xe9, 0xea, 0xf1, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa};
constexpr uint8_t kAcChromaBits[16] = {0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77};
constexpr uint8_t kAcChromaValues[162] = {
    0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61,
    0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33,
    0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1, 0x17, 0x18,
    0x19, 0x1a, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44,
    0x45, 0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63,
    0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a,
    0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97,
    0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4,
    0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca,
    0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7,
    0xe8, 0xe9, 0xea, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa};

void append_table(std::vector<uint8_t>& out, uint8_t class_and_id, const uint8_t* bits,
                  const uint8_t* values, size_t value_count) {
  out.push_back(class_and_id);
  out.insert(out.end(), bits, bits + 16);
  out.insert(out.end(), values, values + value_count);
}

bool standalone(uint8_t marker) {
  return marker == 0x01 || (marker >= 0xD0 && marker <= 0xD9);  // TEM, RSTn, SOI, EOI
}

// Walks the marker segments from SOI to the first SOS. `visit(offset, marker, segment_size)`
// sees each segment (segment_size includes the marker bytes). Returns the SOS offset, or 0 when
// the structure is broken.
template <typename Visit>
size_t walk_to_sos(const uint8_t* data, size_t size, Visit&& visit) {
  if (size < 4 || data[0] != kMarker || data[1] != kSoi) return 0;
  size_t pos = 2;
  while (pos + 1 < size) {
    if (data[pos] != kMarker) return 0;
    size_t marker_pos = pos;
    while (pos < size && data[pos] == kMarker)
      ++pos;  // fill bytes
    if (pos >= size) return 0;
    const uint8_t marker = data[pos++];
    if (marker == kSos) return marker_pos;
    if (standalone(marker)) {
      if (marker == kEoi) return 0;
      continue;
    }
    if (pos + 2 > size) return 0;
    const size_t length = (static_cast<size_t>(data[pos]) << 8) | data[pos + 1];
    if (length < 2 || pos + length > size) return 0;
    visit(marker_pos, marker, pos + length - marker_pos);
    pos += length;
  }
  return 0;
}

// EOI at the end, allowing the zero padding some cameras append up to bytesused.
bool ends_with_eoi(const uint8_t* data, size_t size) {
  size_t end = size;
  while (end > 2 && data[end - 1] == 0x00)
    --end;
  return end >= 4 && data[end - 2] == kMarker && data[end - 1] == kEoi;
}

}  // namespace

const std::vector<uint8_t>& standard_dht_segment() {
  static const std::vector<uint8_t> segment = [] {
    std::vector<uint8_t> body;
    append_table(body, 0x00, kDcLumaBits, kDcValues, sizeof(kDcValues));
    append_table(body, 0x10, kAcLumaBits, kAcLumaValues, sizeof(kAcLumaValues));
    append_table(body, 0x01, kDcChromaBits, kDcValues, sizeof(kDcValues));
    append_table(body, 0x11, kAcChromaBits, kAcChromaValues, sizeof(kAcChromaValues));
    std::vector<uint8_t> s{kMarker, kDht};
    const size_t length = body.size() + 2;
    s.push_back(static_cast<uint8_t>(length >> 8));
    s.push_back(static_cast<uint8_t>(length & 0xff));
    s.insert(s.end(), body.begin(), body.end());
    return s;
  }();
  return segment;
}

bool jpeg_has_huffman_tables(const uint8_t* data, size_t size) {
  bool found = false;
  walk_to_sos(data, size, [&](size_t, uint8_t marker, size_t) {
    if (marker == kDht) found = true;
  });
  return found;
}

size_t strip_huffman_tables(const uint8_t* jpeg, size_t size, uint8_t* out) {
  size_t copied_to = 0;  // input offset copied so far
  size_t written = 0;
  const size_t sos = walk_to_sos(jpeg, size, [&](size_t offset, uint8_t marker, size_t length) {
    if (marker != kDht) return;
    std::memcpy(out + written, jpeg + copied_to, offset - copied_to);
    written += offset - copied_to;
    copied_to = offset + length;
  });
  if (sos == 0) return 0;
  std::memcpy(out + written, jpeg + copied_to, size - copied_to);
  return written + size - copied_to;
}

// --- MjpegDecoder

MjpegDecoder::MjpegDecoder() : handle_(tjInitDecompress()) {
  if (!handle_) throw std::runtime_error("libjpeg-turbo: tjInitDecompress failed");
}

MjpegDecoder::~MjpegDecoder() {
  tjDestroy(handle_);
}

MjpegStatus MjpegDecoder::decode(const uint8_t* data, size_t size, cv::Mat& out,
                                 std::string* error) {
  // Cheap structural checks first: a truncated USB transfer lacks its EOI.
  if (size < 4 || data[0] != kMarker || data[1] != kSoi || !ends_with_eoi(data, size)) {
    if (error) *error = "not a complete JPEG (SOI/EOI missing; truncated?)";
    return MjpegStatus::kCorrupt;
  }
  bool has_dht = false;
  const size_t sos = walk_to_sos(data, size, [&](size_t, uint8_t marker, size_t) {
    if (marker == kDht) has_dht = true;
  });
  if (sos == 0) {
    if (error) *error = "broken JPEG marker structure";
    return MjpegStatus::kCorrupt;
  }
  const uint8_t* jpeg = data;
  size_t jpeg_size = size;
  if (!has_dht) {
    ++frames_without_huffman_;
    const std::vector<uint8_t>& dht = standard_dht_segment();
    const size_t needed = size + dht.size();
    if (scratch_.size() < needed) scratch_.resize(needed);  // once, for the largest frame
    std::memcpy(scratch_.data(), data, sos);
    std::memcpy(scratch_.data() + sos, dht.data(), dht.size());
    std::memcpy(scratch_.data() + sos + dht.size(), data + sos, size - sos);
    jpeg = scratch_.data();
    jpeg_size = needed;
  }
  tjhandle handle = handle_;
  int width = 0;
  int height = 0;
  int subsampling = 0;
  int colorspace = 0;
  const auto length = static_cast<unsigned long>(jpeg_size);
  if (tjDecompressHeader3(handle, jpeg, length, &width, &height, &subsampling, &colorspace) != 0) {
    if (error) *error = tjGetErrorStr2(handle);
    return MjpegStatus::kCorrupt;
  }
  if (width != out.cols || height != out.rows) {
    if (error) *error = "frame is " + std::to_string(width) + "x" + std::to_string(height);
    return MjpegStatus::kWrongSize;
  }
  // Warnings (corrupt entropy data, premature end) abort too: such frames show garbage.
  if (tjDecompress2(handle, jpeg, length, out.data, width, static_cast<int>(out.step[0]), height,
                    TJPF_BGR, TJFLAG_STOPONWARNING) != 0) {
    if (error) *error = tjGetErrorStr2(handle);
    return MjpegStatus::kCorrupt;
  }
  return MjpegStatus::kOk;
}

// --- MjpegEncoder

MjpegEncoder::MjpegEncoder() : handle_(tjInitCompress()) {
  if (!handle_) throw std::runtime_error("libjpeg-turbo: tjInitCompress failed");
}

MjpegEncoder::~MjpegEncoder() {
  tjDestroy(handle_);
}

size_t MjpegEncoder::max_size(int width, int height) {
  return static_cast<size_t>(tjBufSize(width, height, TJSAMP_422));
}

size_t MjpegEncoder::encode(const cv::Mat& bgr, int quality, uint8_t* out, size_t capacity) {
  if (bgr.type() != CV_8UC3 || capacity < max_size(bgr.cols, bgr.rows)) return 0;
  unsigned char* buffer = out;
  unsigned long size = static_cast<unsigned long>(capacity);
  if (tjCompress2(handle_, bgr.data, bgr.cols, static_cast<int>(bgr.step[0]), bgr.rows, TJPF_BGR,
                  &buffer, &size, TJSAMP_422, quality, TJFLAG_NOREALLOC) != 0) {
    return 0;
  }
  return static_cast<size_t>(size);
}

}  // namespace ego3dpose::capture
