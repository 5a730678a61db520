// No heap allocation per frame in steady state: this executable counts every operator new
// (C++ allocations of our code, OpenCV and the emulator) while frames stream.
// libjpeg-turbo's own working memory is malloc'ed inside the library per decoded image and is
// not seen here (docs/capture.md).
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <new>

#include <gtest/gtest.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/capture/v4l2_source.hpp>

namespace {
std::atomic<uint64_t> g_allocations{0};
}

// GCC at -O1 reports the free() in these replacements as a new/free mismatch: they are the
// replacement allocation functions themselves, which pair malloc with free.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  return operator new(size);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

using namespace ego3dpose::capture;
using namespace std::chrono_literals;

namespace {

uint64_t allocations_over_frames(CaptureConfig config, int frames) {
  V4l2Emulator emu;
  EmulatedCameraSpec spec = EmulatedCameraSpec::uvc({{config.width, config.height}});
  spec.huffman_tables = false;  // exercise the DHT insertion path too
  emu.add_camera("/dev/video0", spec);
  emu.add_camera("/dev/video2", spec);
  V4l2Source source(config, emu);
  EXPECT_TRUE(source.start().ok);
  for (int i = 0; i < 20; ++i)
    EXPECT_EQ(source.next(1s).status, FrameStatus::kOk);  // warm-up
  const uint64_t before = g_allocations.load();
  for (int i = 0; i < frames; ++i) {
    NextResult r = source.next(1s);
    EXPECT_EQ(r.status, FrameStatus::kOk);
  }
  return g_allocations.load() - before;
}

}  // namespace

TEST(SteadyState, SideBySideMjpegAllocatesNothingPerFrame) {
  CaptureConfig c;
  c.source = SourceKind::kV4l2SideBySide;
  c.pixel_format = "mjpeg";
  c.width = 320;
  c.height = 120;
  EXPECT_EQ(allocations_over_frames(c, 100), 0u);
}

TEST(SteadyState, PairYuyvAllocatesNothingPerFrame) {
  CaptureConfig c;
  c.source = SourceKind::kV4l2Pair;
  c.devices = {"/dev/video0", "/dev/video2"};
  c.pixel_format = "yuyv";
  c.width = 160;
  c.height = 120;
  EXPECT_EQ(allocations_over_frames(c, 100), 0u);
}

TEST(SteadyState, TheCounterSeesAllocations) {
  const uint64_t before = g_allocations.load();
  auto* p = new std::vector<int>(1000);
  const uint64_t after = g_allocations.load();
  delete p;
  EXPECT_GE(after - before, 2u);
}
