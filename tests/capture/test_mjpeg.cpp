#include <algorithm>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/capture/mjpeg.hpp>

using namespace ego3dpose::capture;

namespace {

cv::Mat test_image(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uchar>(x * 255 / width), static_cast<uchar>(y * 255 / height), 128);
    }
  }
  return image;
}

std::vector<uint8_t> encode(const cv::Mat& image) {
  MjpegEncoder encoder;
  std::vector<uint8_t> out(MjpegEncoder::max_size(image.cols, image.rows));
  out.resize(encoder.encode(image, 90, out.data(), out.size()));
  return out;
}

// The table payloads (after each FFC4 length) of every DHT segment before SOS.
std::vector<uint8_t> dht_payloads(const std::vector<uint8_t>& jpeg) {
  std::vector<uint8_t> out;
  size_t pos = 2;
  while (pos + 4 <= jpeg.size() && jpeg[pos] == 0xFF && jpeg[pos + 1] != 0xDA) {
    const size_t length = (static_cast<size_t>(jpeg[pos + 2]) << 8) | jpeg[pos + 3];
    if (jpeg[pos + 1] == 0xC4)
      out.insert(out.end(), jpeg.begin() + static_cast<long>(pos + 4),
                 jpeg.begin() + static_cast<long>(pos + 2 + length));
    pos += 2 + length;
  }
  return out;
}

double max_abs_diff(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_INF);
}

}  // namespace

TEST(Mjpeg, OurStandardTablesAreTheOnesLibjpegTurboWrites) {
  // libjpeg-turbo writes the ISO 10918-1 K.3 tables unless told to optimise them.
  const std::vector<uint8_t> jpeg = encode(test_image(64, 32));
  const std::vector<uint8_t>& ours = standard_dht_segment();
  ASSERT_EQ(ours[0], 0xFF);
  ASSERT_EQ(ours[1], 0xC4);
  EXPECT_EQ(static_cast<size_t>((ours[2] << 8) | ours[3]), ours.size() - 2);
  const std::vector<uint8_t> payload(ours.begin() + 4, ours.end());
  EXPECT_EQ(payload, dht_payloads(jpeg));
}

TEST(Mjpeg, DecodesFramesWithAndWithoutHuffmanTables) {
  const cv::Mat image = test_image(64, 32);
  const std::vector<uint8_t> jpeg = encode(image);
  ASSERT_TRUE(jpeg_has_huffman_tables(jpeg.data(), jpeg.size()));
  std::vector<uint8_t> stripped(jpeg.size());
  stripped.resize(strip_huffman_tables(jpeg.data(), jpeg.size(), stripped.data()));
  EXPECT_FALSE(jpeg_has_huffman_tables(stripped.data(), stripped.size()));
  // The four tables (416 bytes) and 4 bytes of marker and length per DHT segment are gone.
  const size_t tables = standard_dht_segment().size() - 4;
  EXPECT_LE(stripped.size(), jpeg.size() - tables - 4);
  EXPECT_GE(stripped.size(), jpeg.size() - tables - 4 * 4);

  MjpegDecoder decoder;
  cv::Mat with(32, 64, CV_8UC3);
  cv::Mat without(32, 64, CV_8UC3);
  ASSERT_EQ(decoder.decode(jpeg.data(), jpeg.size(), with), MjpegStatus::kOk);
  EXPECT_EQ(decoder.frames_without_huffman(), 0u);
  ASSERT_EQ(decoder.decode(stripped.data(), stripped.size(), without), MjpegStatus::kOk);
  EXPECT_EQ(decoder.frames_without_huffman(), 1u);
  EXPECT_EQ(max_abs_diff(with, without), 0.0);
  EXPECT_LT(max_abs_diff(with, image), 24.0);
}

TEST(Mjpeg, TruncatedFramesAreCorrupt) {
  const std::vector<uint8_t> jpeg = encode(test_image(64, 32));
  MjpegDecoder decoder;
  cv::Mat out(32, 64, CV_8UC3);
  std::string error;
  EXPECT_EQ(decoder.decode(jpeg.data(), jpeg.size() / 2, out, &error), MjpegStatus::kCorrupt);
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  EXPECT_EQ(decoder.decode(jpeg.data(), 3, out), MjpegStatus::kCorrupt);
}

TEST(Mjpeg, ScanDataEndingEarlyIsCorrupt) {
  std::vector<uint8_t> jpeg = encode(test_image(64, 32));
  // A premature EOI in the middle of the scan, the rest of the frame lost.
  const size_t cut = jpeg.size() * 3 / 4;
  jpeg[cut] = 0xFF;
  jpeg[cut + 1] = 0xD9;
  jpeg.resize(cut + 2);
  MjpegDecoder decoder;
  cv::Mat out(32, 64, CV_8UC3);
  std::string error;
  EXPECT_EQ(decoder.decode(jpeg.data(), jpeg.size(), out, &error), MjpegStatus::kCorrupt);
  EXPECT_FALSE(error.empty());
}

TEST(Mjpeg, GarbageIsCorruptNotACrash) {
  std::vector<uint8_t> garbage(500);
  for (size_t i = 0; i < garbage.size(); ++i)
    garbage[i] = static_cast<uint8_t>(i * 37 + 11);
  garbage[0] = 0xFF;
  garbage[1] = 0xD8;
  garbage[498] = 0xFF;
  garbage[499] = 0xD9;
  MjpegDecoder decoder;
  cv::Mat out(32, 64, CV_8UC3);
  EXPECT_EQ(decoder.decode(garbage.data(), garbage.size(), out), MjpegStatus::kCorrupt);
}

TEST(Mjpeg, AFrameOfAnotherSizeIsWrongSize) {
  const std::vector<uint8_t> jpeg = encode(test_image(64, 32));
  MjpegDecoder decoder;
  cv::Mat out(48, 64, CV_8UC3);
  std::string error;
  EXPECT_EQ(decoder.decode(jpeg.data(), jpeg.size(), out, &error), MjpegStatus::kWrongSize);
  EXPECT_EQ(error, "frame is 64x32");
}

TEST(Mjpeg, TrailingZeroPaddingIsAccepted) {
  std::vector<uint8_t> jpeg = encode(test_image(64, 32));
  jpeg.resize(jpeg.size() + 100, 0);  // some cameras pad bytesused
  MjpegDecoder decoder;
  cv::Mat out(32, 64, CV_8UC3);
  EXPECT_EQ(decoder.decode(jpeg.data(), jpeg.size(), out), MjpegStatus::kOk);
}

TEST(Mjpeg, RandomlyDamagedFramesNeverCrashTheDecoder) {
  // A small in-test fuzz: flip, cut and splice bytes of valid frames (with and without tables);
  // every result must be a clean status. Run under ASan/UBSan in the sanitizer build.
  cv::Mat noisy = test_image(128, 64);
  cv::RNG rng(7);
  cv::Mat noise(noisy.size(), CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 40);
  noisy += noise;  // busy content: most of the frame is entropy-coded data
  const std::vector<uint8_t> base = encode(noisy);
  std::vector<uint8_t> stripped(base.size());
  stripped.resize(strip_huffman_tables(base.data(), base.size(), stripped.data()));
  MjpegDecoder decoder;
  cv::Mat out(64, 128, CV_8UC3);
  uint64_t state = 12345;
  auto next = [&state] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<uint32_t>(state >> 33);
  };
  int ok = 0;
  int corrupt = 0;
  for (int i = 0; i < 3000; ++i) {
    std::vector<uint8_t> frame = (i % 2) ? base : stripped;
    // Damage inside the frame, keeping SOI and EOI, so most frames reach libjpeg-turbo.
    const int edits = 1 + static_cast<int>(next() % 4);
    for (int e = 0; e < edits; ++e) {
      const size_t at = 2 + next() % (frame.size() - 4);
      switch (next() % 4) {
        case 0:
          frame[at] = static_cast<uint8_t>(next());
          break;
        case 1:
          frame[at] ^= static_cast<uint8_t>(1u << (next() % 8));
          break;
        case 2:
          frame.insert(frame.begin() + static_cast<long>(at), 0xFF);
          break;
        default:  // lose a run of bytes, as a dropped USB packet
          frame.erase(
              frame.begin() + static_cast<long>(at),
              frame.begin() + static_cast<long>(std::min(at + 1 + next() % 64, frame.size() - 2)));
          break;
      }
    }
    const MjpegStatus s = decoder.decode(frame.data(), frame.size(), out);
    ok += s == MjpegStatus::kOk;
    corrupt += s == MjpegStatus::kCorrupt;
  }
  RecordProperty("ok", ok);
  RecordProperty("corrupt", corrupt);
  // Damage can leave a decodable (wrong-looking) image, rarely: with STOPONWARNING almost any
  // desynchronised entropy data ends in a libjpeg-turbo warning, so nearly all are caught.
  EXPECT_GT(corrupt, 2900);
}
