// The production V4L2 sources (V4l2Source) against the emulated kernel: negotiation, streaming,
// pairing, side-by-side split, MJPEG handling, faults and recovery. Time is the emulator's
// virtual clock: next() waits by poll(), which jumps to the next frame.
#include <chrono>
#include <set>
#include <stdexcept>

#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <opencv2/core.hpp>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/v4l2_device.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/capture/v4l2_source.hpp>

using namespace ego3dpose::capture;
using namespace std::chrono_literals;

namespace {

constexpr int64_t kPeriod = 1'000'000'000 / 30;

EmulatedCameraSpec mono(int level, std::vector<std::pair<int, int>> sizes = {{160, 120}}) {
  EmulatedCameraSpec spec = EmulatedCameraSpec::uvc(std::move(sizes));
  spec.left_level = level;
  spec.right_level = level;
  return spec;
}

CaptureConfig pair_config(const std::string& format = "yuyv") {
  CaptureConfig c;
  c.source = SourceKind::kV4l2Pair;
  c.devices = {"/dev/video0", "/dev/video2"};
  c.pixel_format = format;
  c.width = 160;
  c.height = 120;
  c.fps = 30;
  return c;
}

CaptureConfig sbs_config(const std::string& format = "mjpeg") {
  CaptureConfig c;
  c.source = SourceKind::kV4l2SideBySide;
  c.devices = {"/dev/video0"};
  c.pixel_format = format;
  c.width = 320;
  c.height = 120;
  c.fps = 30;
  return c;
}

EmulatedCameraSpec sbs_camera() {
  EmulatedCameraSpec spec = EmulatedCameraSpec::uvc({{320, 120}, {160, 60}});
  spec.left_level = 50;
  spec.right_level = 200;
  return spec;
}

double mean_level(const cv::Mat& image) {
  return cv::mean(image)[0];
}

// Takes frames until `n` were delivered; fails on anything but ok/timeout.
std::vector<StereoFrame> take(FrameSource& source, int n) {
  std::vector<StereoFrame> frames;
  for (int tries = 0; static_cast<int>(frames.size()) < n && tries < 10 * n; ++tries) {
    NextResult r = source.next(200ms);
    if (r.status == FrameStatus::kOk) {
      frames.push_back(std::move(r.frame));
      // Keep only what the consumer may hold; the rest returns to the pool.
      if (frames.size() > 1) frames.erase(frames.begin(), frames.end() - 1);
      continue;
    }
    if (r.status != FrameStatus::kTimeout) {
      ADD_FAILURE() << "next(): " << to_string(r.status) << " " << r.message;
      break;
    }
  }
  return frames;
}

int count_ok(FrameSource& source, int calls, std::chrono::nanoseconds timeout = 200ms) {
  int ok = 0;
  for (int i = 0; i < calls; ++i) {
    if (source.next(timeout).status == FrameStatus::kOk) ++ok;
  }
  return ok;
}

// After a clock fault on a pair: within 2 s pairs come again, of truly simultaneous frames
// (same sequence number), timed on the true clock, and then every frame pairs.
void expect_pairing_recovers(V4l2Source& source, V4l2Emulator& emu) {
  int ok = 0;
  for (int i = 0; i < 60; ++i) {
    if (source.next(200ms).status == FrameStatus::kOk) ++ok;
  }
  const CaptureConfig defaults;
  EXPECT_GE(ok, 60 - defaults.timestamp_resync_frames - 5);
  const std::vector<StereoFrame> frames = take(source, 10);
  ASSERT_EQ(frames.size(), 1u);
  const StereoFrame& f = frames.back();
  EXPECT_LE(std::llabs(f.eye_timestamp_ns[0] - f.eye_timestamp_ns[1]), kPeriod / 2);
  EXPECT_EQ(f.eye_sequence[0], f.eye_sequence[1]);
  EXPECT_LE(f.timestamp_ns, emu.now_ns());
  EXPECT_GT(f.timestamp_ns, emu.now_ns() - 3 * kPeriod);
  EXPECT_EQ(count_ok(source, 30), 30);
}

}  // namespace

TEST(V4l2Source, NegotiatesTheConfiguredFormatSizeAndRate) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Device device(emu);
  ASSERT_TRUE(device.open("/dev/video0").ok());
  const IoStatus s = device.negotiate(V4L2_PIX_FMT_MJPEG, 160, 60, 15);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_EQ(device.format().width, 160);
  EXPECT_EQ(device.format().height, 60);
  EXPECT_EQ(device.format().frame_period_ns, 1'000'000'000 / 15);
  // A rate the camera lacks gets the nearest one it has, read back from the driver.
  ASSERT_TRUE(device.negotiate(V4L2_PIX_FMT_YUYV, 320, 120, 25).ok());
  EXPECT_EQ(device.format().frame_period_ns, kPeriod);
  EXPECT_EQ(device.format().bytes_per_line, 640u);
}

TEST(V4l2Source, StartFailsClearlyWhenTheCameraLacksTheSize) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  CaptureConfig c = sbs_config();
  c.width = 2560;
  c.height = 960;
  V4l2Source source(c, emu);
  const StartResult r = source.start();
  ASSERT_FALSE(r.ok);
  EXPECT_NE(r.message.find("'/dev/video0' VIDIOC_S_FMT"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("2560x960"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("320x120"), std::string::npos) << r.message;
  EXPECT_EQ(emu.open_files(), 0) << "a failed start must close the device";
}

TEST(V4l2Source, SideBySideSplitsAtHalfWidth) {
  for (const char* format : {"mjpeg", "yuyv"}) {
    V4l2Emulator emu;
    emu.add_camera("/dev/video0", sbs_camera());
    V4l2Source source(sbs_config(format), emu);
    ASSERT_TRUE(source.start().ok);
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << format << ": " << r.message;
    EXPECT_EQ(r.frame.left.cols, 160);
    EXPECT_EQ(r.frame.right.cols, 160);
    EXPECT_EQ(r.frame.left.rows, 120);
    EXPECT_EQ(r.frame.left.type(), CV_8UC3);
    EXPECT_NEAR(mean_level(r.frame.left), 50, 4) << format;
    EXPECT_NEAR(mean_level(r.frame.right), 200, 4) << format;
    EXPECT_EQ(r.frame.right.data, r.frame.left.data + 160 * 3) << "views into one pool buffer";
    EXPECT_EQ(r.frame.eye_sequence[0], r.frame.eye_sequence[1]);
    EXPECT_EQ(r.frame.timestamp_ns, r.frame.eye_timestamp_ns[0]);
  }
}

TEST(V4l2Source, SideBySideSwapExchangesTheEyes) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  CaptureConfig c = sbs_config();
  c.swap_lr = true;
  V4l2Source source(c, emu);
  ASSERT_TRUE(source.start().ok);
  NextResult r = source.next(1s);
  ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
  EXPECT_NEAR(mean_level(r.frame.left), 200, 4);
  EXPECT_NEAR(mean_level(r.frame.right), 50, 4);
}

TEST(V4l2Source, StreamsAtTheCameraRateWithDriverTimestamps) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config(), emu);
  const int64_t t0 = emu.now_ns();
  ASSERT_TRUE(source.start().ok);
  int64_t last = 0;
  for (uint64_t i = 0; i < 30; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
    EXPECT_EQ(r.frame.sequence, i);
    EXPECT_EQ(r.frame.eye_sequence[0], i);
    // Frame i was exposed at STREAMON + i periods (µs resolution in struct timeval).
    EXPECT_NEAR(static_cast<double>(r.frame.timestamp_ns - t0), static_cast<double>(i * kPeriod),
                1000.0);
    EXPECT_GT(r.frame.timestamp_ns, last);
    EXPECT_LE(r.frame.timestamp_ns, emu.now_ns()) << "captured before it was delivered";
    last = r.frame.timestamp_ns;
  }
  EXPECT_EQ(source.counters().delivered, 30u);
  EXPECT_EQ(source.counters().dropped(), 0u);
}

TEST(V4l2Source, PairsByNearestTimestampDespiteJitterAndADelayedEye) {
  V4l2Emulator emu;
  EmulatedCameraSpec left = mono(60);
  left.jitter_ns = 3'000'000;
  left.seed = 7;
  EmulatedCameraSpec right = mono(180);
  right.phase_ns = 7'000'000;  // exposes 7 ms later
  right.jitter_ns = 3'000'000;
  right.seed = 11;
  right.delivery_delay_ns = 45'000'000;  // and arrives more than a frame later
  emu.add_camera("/dev/video0", left);
  emu.add_camera("/dev/video2", right);
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  const int64_t tolerance = kPeriod / 2;
  for (int i = 0; i < 60; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
    const StereoFrame& f = r.frame;
    EXPECT_LE(std::llabs(f.eye_timestamp_ns[0] - f.eye_timestamp_ns[1]), tolerance);
    EXPECT_EQ(f.eye_sequence[0], f.eye_sequence[1]) << "frame " << i << " paired with a neighbour";
    EXPECT_NEAR(mean_level(f.left), 60, 4);
    EXPECT_NEAR(mean_level(f.right), 180, 4);
    EXPECT_GE(f.timestamp_ns, std::min(f.eye_timestamp_ns[0], f.eye_timestamp_ns[1]));
    EXPECT_LE(f.timestamp_ns, std::max(f.eye_timestamp_ns[0], f.eye_timestamp_ns[1]));
  }
  EXPECT_EQ(source.counters().unpaired, 0u);
}

TEST(V4l2Source, PairsByTimestampNotBySequenceNumber) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  EmulatedCameraSpec right = mono(180);
  // The right camera's counter starts two frames late but its clock agrees: right frame j is
  // exposed with left frame j + 2.
  right.phase_ns = 2 * kPeriod + 1'000'000;
  emu.add_camera("/dev/video2", right);
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  for (int i = 0; i < 20; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
    EXPECT_EQ(r.frame.eye_sequence[0], r.frame.eye_sequence[1] + 2);
  }
  // Left frames 0 and 1 had no partner.
  EXPECT_EQ(source.counters().unpaired, 2u);
}

TEST(V4l2Source, OneEyeStoppingDropsAndCountsUnpairedFramesThenRecovers) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  emu.add_camera("/dev/video2", mono(180));
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 5), 5);
  emu.stop_frames("/dev/video2", true);
  // 10 left frames arrive while the right eye is silent.
  EXPECT_EQ(source.next(std::chrono::nanoseconds(10 * kPeriod)).status, FrameStatus::kTimeout);
  emu.stop_frames("/dev/video2", false);
  ASSERT_EQ(count_ok(source, 5), 5);
  const DropCounters c = source.counters();
  EXPECT_GE(c.unpaired, 9u);
  EXPECT_LE(c.unpaired, 11u);
  EXPECT_EQ(c.delivered, 10u);
}

TEST(V4l2Source, AnEyeSilentForLongReportsNoSignal) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  emu.add_camera("/dev/video2", mono(180));
  CaptureConfig c = pair_config();
  c.no_signal_after_ms = 500;
  V4l2Source source(c, emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  emu.stop_frames("/dev/video2", true);
  EXPECT_EQ(source.next(200ms).status, FrameStatus::kTimeout);
  const NextResult r = source.next(400ms);
  EXPECT_EQ(r.status, FrameStatus::kNoSignal);
  EXPECT_NE(r.message.find("no frame pair"), std::string::npos) << r.message;
}

TEST(V4l2Source, MjpegWithAndWithoutHuffmanTables) {
  V4l2Emulator emu;
  EmulatedCameraSpec spec = sbs_camera();
  spec.huffman_tables = false;  // like many UVC cameras
  emu.add_camera("/dev/video0", spec);
  V4l2Source source(sbs_config("mjpeg"), emu);
  ASSERT_TRUE(source.start().ok);
  for (int i = 0; i < 5; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
    EXPECT_NEAR(mean_level(r.frame.left), 50, 4);
    EXPECT_NEAR(mean_level(r.frame.right), 200, 4);
  }
  emu.set_huffman_tables("/dev/video0", true);
  EXPECT_EQ(count_ok(source, 5), 5);
  EXPECT_EQ(source.counters().corrupt, 0u);
}

TEST(V4l2Source, CorruptAndTruncatedMjpegFramesAreDroppedAndCounted) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config("mjpeg"), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 2), 2);
  emu.corrupt_frames("/dev/video0", Corruption::kTruncated, 3);
  ASSERT_EQ(count_ok(source, 3), 3);
  EXPECT_EQ(source.counters().corrupt, 3u);
  emu.corrupt_frames("/dev/video0", Corruption::kGarbage, 2);
  ASSERT_EQ(count_ok(source, 3), 3);
  EXPECT_EQ(source.counters().corrupt, 5u);
  emu.corrupt_frames("/dev/video0", Corruption::kDriverError, 1);
  ASSERT_EQ(count_ok(source, 1), 1);
  EXPECT_EQ(source.counters().corrupt, 6u);
  EXPECT_EQ(source.counters().delivered, 9u);
  // Every delivered frame is a clean one.
  NextResult r = source.next(1s);
  ASSERT_EQ(r.status, FrameStatus::kOk);
  EXPECT_NEAR(mean_level(r.frame.left), 50, 4);
}

TEST(V4l2Source, WrongSizeFramesAreRejected) {
  for (const char* format : {"mjpeg", "yuyv"}) {
    V4l2Emulator emu;
    emu.add_camera("/dev/video0", sbs_camera());
    V4l2Source source(sbs_config(format), emu);
    ASSERT_TRUE(source.start().ok);
    emu.wrong_size_frames("/dev/video0", 2);
    ASSERT_EQ(count_ok(source, 3), 3) << format;
    EXPECT_EQ(source.counters().wrong_size, 2u) << format;
  }
}

TEST(V4l2Source, SurvivesAnEagainStorm) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  emu.add_camera("/dev/video2", mono(180));
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  emu.eagain_storm("/dev/video0", 500);
  emu.eagain_storm("/dev/video2", 300);
  const int ok = count_ok(source, 10, 1s);
  EXPECT_EQ(ok, 10);
  EXPECT_TRUE(source.connected());
}

TEST(V4l2Source, TimestampsGoingBackOrStallingAreDroppedAndCounted) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  emu.stall_timestamps("/dev/video0", 3);
  ASSERT_EQ(count_ok(source, 2), 2);
  EXPECT_EQ(source.counters().bad_timestamp, 3u);
  // Back by 10 frame periods and staying there: the frames are dropped until
  // timestamp_resync_frames of them in a row prove a new timeline, which is then moved onto the
  // old one, so delivered timestamps keep rising at the frame rate.
  const int64_t before = take(source, 1).at(0).timestamp_ns;
  emu.jump_timestamps("/dev/video0", -10 * kPeriod);
  const uint64_t bad_before = source.counters().bad_timestamp;
  std::vector<int64_t> after;
  for (int i = 0; i < 100 && after.size() < 5; ++i) {
    NextResult r = source.next(200ms);
    if (r.status == FrameStatus::kOk) after.push_back(r.frame.timestamp_ns);
  }
  ASSERT_EQ(after.size(), 5u);
  const CaptureConfig defaults;
  EXPECT_EQ(source.counters().bad_timestamp - bad_before,
            static_cast<uint64_t>(defaults.timestamp_resync_frames - 1));
  EXPECT_GT(after[0], before);
  // The gap is the dropped frames' time, not 10 periods less.
  EXPECT_NEAR(static_cast<double>(after[0] - before),
              static_cast<double>(defaults.timestamp_resync_frames * kPeriod), kPeriod / 2.0);
  for (size_t i = 1; i < after.size(); ++i)
    EXPECT_NEAR(static_cast<double>(after[i] - after[i - 1]), kPeriod, 1e6);
}

// The soak run's finding: one eye's clock jumps back and stays off, which used to leave every
// frame unpaired for good. Pairing resumes once the jump is seen to persist.
TEST(V4l2Source, PairingResumesAfterOneEyesClockJumpsBack) {
  for (const int64_t jump : {int64_t{-1'000'000'000}, -10 * kPeriod}) {
    V4l2Emulator emu;
    emu.add_camera("/dev/video0", mono(60));
    emu.add_camera("/dev/video2", mono(180));
    V4l2Source source(pair_config(), emu);
    ASSERT_TRUE(source.start().ok);
    ASSERT_EQ(count_ok(source, 5), 5);
    emu.jump_timestamps("/dev/video2", jump);
    SCOPED_TRACE("jump " + std::to_string(jump / 1'000'000) + " ms");
    expect_pairing_recovers(source, emu);
  }
}

// The soak run's second finding: after a reconnect both eyes start afresh, so an offset one
// eye's clock already had shows no jump; it is the pairing that must find it.
TEST(V4l2Source, EyesWhoseClocksDifferFromTheStartArePairedWithTheOffset) {
  const std::vector<std::pair<const char*, int64_t>> cases = {{"/dev/video2", -1'000'000'000},
                                                              {"/dev/video2", 250'000'000},
                                                              {"/dev/video0", -1'000'000'000}};
  for (const auto& [off_eye, offset] : cases) {
    SCOPED_TRACE(std::string(off_eye) + " off by " + std::to_string(offset / 1'000'000) + " ms");
    V4l2Emulator emu;
    emu.add_camera("/dev/video0", mono(60));
    emu.add_camera("/dev/video2", mono(180));
    emu.jump_timestamps(off_eye, offset);
    V4l2Source source(pair_config(), emu);
    ASSERT_TRUE(source.start().ok);
    expect_pairing_recovers(source, emu);
  }
}

TEST(V4l2Source, AnUnpluggedCameraReportsNoSignalAndResumesAfterReplug) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  emu.unplug("/dev/video0");
  NextResult r = source.next(500ms);
  EXPECT_EQ(r.status, FrameStatus::kNoSignal);
  EXPECT_NE(r.message.find("'/dev/video0'"), std::string::npos) << r.message;
  EXPECT_FALSE(source.connected());
  // The lost device's file and mappings were given back.
  EXPECT_EQ(emu.open_files(), 0);
  for (int i = 0; i < 5; ++i)
    EXPECT_EQ(source.next(1s).status, FrameStatus::kNoSignal);
  emu.replug("/dev/video0");
  // Back-off is at most retry_max_ms (1 s by default).
  NextResult back;
  for (int i = 0; i < 4 && back.status != FrameStatus::kOk; ++i)
    back = source.next(1s);
  ASSERT_EQ(back.status, FrameStatus::kOk) << back.message;
  EXPECT_EQ(source.counters().reconnects, 1u);
  EXPECT_NEAR(mean_level(back.frame.left), 50, 4);
  EXPECT_EQ(count_ok(source, 5), 5);
}

TEST(V4l2Source, ACameraMissingAtStartIsAwaited) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  emu.unplug("/dev/video0");
  V4l2Source source(sbs_config(), emu);
  ASSERT_TRUE(source.start().ok) << "a missing camera is no_signal, not a start-up error";
  EXPECT_EQ(source.next(300ms).status, FrameStatus::kNoSignal);
  emu.replug("/dev/video0");
  NextResult r;
  for (int i = 0; i < 4 && r.status != FrameStatus::kOk; ++i)
    r = source.next(1s);
  EXPECT_EQ(r.status, FrameStatus::kOk) << r.message;
}

TEST(V4l2Source, PairUnplugOfOneEyeRecoversBoth) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  emu.add_camera("/dev/video2", mono(180));
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  emu.unplug("/dev/video2");
  const NextResult lost = source.next(300ms);
  EXPECT_EQ(lost.status, FrameStatus::kNoSignal);
  EXPECT_NE(lost.message.find("/dev/video2"), std::string::npos) << lost.message;
  emu.replug("/dev/video2");
  NextResult r;
  for (int i = 0; i < 4 && r.status != FrameStatus::kOk; ++i)
    r = source.next(1s);
  ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
  EXPECT_EQ(r.frame.eye_sequence[0], r.frame.eye_sequence[1]);
}

TEST(V4l2Source, FramesComeFromAFixedSetOfPoolBuffers) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", mono(60));
  emu.add_camera("/dev/video2", mono(180));
  V4l2Source source(pair_config(), emu);
  ASSERT_TRUE(source.start().ok);
  std::set<const uchar*> addresses;
  for (int i = 0; i < 100; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk);
    addresses.insert(r.frame.left.data);
    addresses.insert(r.frame.right.data);
  }
  EXPECT_LE(addresses.size(), 8u) << "buffers are reused, not allocated per frame";
}

TEST(V4l2Source, AConsumerHoldingTooManyFramesExhaustsThePoolWithoutHarm) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  CaptureConfig c = sbs_config();
  c.frames_in_flight = 1;
  V4l2Source source(c, emu);
  ASSERT_TRUE(source.start().ok);
  std::vector<StereoFrame> held;
  for (int i = 0; i < 8; ++i) {
    NextResult r = source.next(200ms);
    if (r.status == FrameStatus::kOk) held.push_back(std::move(r.frame));
  }
  EXPECT_GT(source.counters().pool_exhausted, 0u);
  held.clear();  // leases go back
  EXPECT_EQ(count_ok(source, 3), 3);
}

TEST(V4l2Device, ErrorsNameTheDeviceTheOperationAndErrno) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video2", sbs_camera());
  V4l2Device device(emu);
  ASSERT_TRUE(device.open("/dev/video2").ok());
  ASSERT_TRUE(device.negotiate(V4L2_PIX_FMT_YUYV, 320, 120, 30).ok());
  ASSERT_TRUE(device.start_streaming(4).ok());
  EXPECT_EQ(device.buffer_count(), 4);
  emu.unplug("/dev/video2");
  DriverBufferLease buffer;
  const IoStatus s = device.dequeue(buffer);
  EXPECT_EQ(s.err, ENODEV);
  EXPECT_TRUE(s.device_lost());
  EXPECT_EQ(s.message, "'/dev/video2' VIDIOC_DQBUF: No such device");
  device.close();
  EXPECT_EQ(emu.stats("/dev/video2").mappings, 0);
  const IoStatus again = device.open("/dev/video2");
  EXPECT_EQ(again.message, "'/dev/video2' open: No such file or directory");
}

TEST(V4l2Device, LeasesRequeueTheirDriverBuffer) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Device device(emu);
  ASSERT_TRUE(device.open("/dev/video0").ok());
  ASSERT_TRUE(device.negotiate(V4L2_PIX_FMT_YUYV, 320, 120, 30).ok());
  ASSERT_TRUE(device.start_streaming(2).ok());
  std::set<int> seen;
  for (int i = 0; i < 10; ++i) {
    pollfd p{device.fd(), POLLIN, 0};
    ASSERT_EQ(emu.poll(&p, 1, 1000), 1);
    DriverBufferLease buffer;
    ASSERT_TRUE(device.dequeue(buffer).ok());
    EXPECT_EQ(buffer.bytes_used(), 320u * 120u * 2u);
    EXPECT_EQ(buffer.sequence(), static_cast<uint32_t>(i)) << "no frame lost: buffers came back";
    seen.insert(buffer.index());
  }  // each lease re-queues as it goes out of scope
  EXPECT_EQ(seen.size(), 2u);
  EXPECT_EQ(emu.stats("/dev/video0").frames_lost_no_buffer, 0u);
}

TEST(V4l2Source, AZeroTimeoutTakesAFrameThatIsReady) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config(), emu);
  ASSERT_TRUE(source.start().ok);
  EXPECT_EQ(source.next(0ns).status, FrameStatus::kTimeout) << "the first frame is not done yet";
  emu.advance(kPeriod);
  EXPECT_EQ(source.next(0ns).status, FrameStatus::kOk);
}

TEST(V4l2Source, StopsAndStartsAgain) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", sbs_camera());
  V4l2Source source(sbs_config(), emu);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(count_ok(source, 3), 3);
  source.stop();
  EXPECT_EQ(emu.open_files(), 0);
  EXPECT_EQ(emu.stats("/dev/video0").mappings, 0);
  EXPECT_EQ(source.next(100ms).status, FrameStatus::kError);
  ASSERT_TRUE(source.start().ok);
  EXPECT_EQ(count_ok(source, 3), 3);
}
