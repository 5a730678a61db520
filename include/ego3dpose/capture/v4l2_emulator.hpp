#pragma once
// An emulated kernel with V4L2 UVC-like capture nodes, at the Syscalls boundary.
//
// It follows the kernel's (videobuf2 + uvcvideo) semantics for the calls the capture code makes:
// QUERYCAP, ENUM_FMT, ENUM_FRAMESIZES, ENUM_FRAMEINTERVALS, G/S_FMT (the driver adjusts to the
// nearest size it has and substitutes its default format for an unknown one), G/S_PARM (nearest
// rate), REQBUFS (EBUSY while streaming or mapped, count 0 frees), QUERYBUF, QBUF (EINVAL for a
// bad index or a buffer already queued), DQBUF (EINVAL when not streaming, EAGAIN when empty in
// non-blocking mode), STREAMON/OFF (OFF returns every buffer to userspace), poll (POLLIN when a
// buffer is done, POLLERR when not streaming, POLLERR|POLLHUP after an unplug), ENODEV for every
// call on a file of an unplugged device while its mappings stay valid until munmap, and a
// replug that makes the node openable again. Only one file may own the buffer queue (EBUSY).
//
// Frames are produced on a virtual CLOCK_MONOTONIC: frame k of a stream is captured at
// STREAMON + phase + k·period (+ jitter) and completes after a delivery delay; it fills the
// oldest queued buffer, or is lost in the "driver" when none is queued (the sequence number
// still advances, as with uvcvideo). poll() and blocking waits move the clock forward to the
// next event instead of sleeping, so tests are fast and deterministic. With EmulatorClock::kReal
// the clock is CLOCK_MONOTONIC and poll() really waits (a fault wakes it): for tests of the whole
// daemon, whose pipeline and server threads run in real time.
//
// Thread contract: thread-safe (one mutex); the fault hooks may be called between capture calls.

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <ego3dpose/capture/syscalls.hpp>

namespace ego3dpose::capture {

struct EmulatedFormat {
  uint32_t fourcc = 0;  // V4L2_PIX_FMT_MJPEG or V4L2_PIX_FMT_YUYV
  std::vector<std::pair<int, int>> sizes;
  std::vector<int> fps{30, 15};  // discrete rates, highest first
};

struct EmulatedCameraSpec {
  std::string driver = "uvcvideo";
  std::string card = "Emulated USB Camera";
  std::string bus_info = "usb-emulated-1";
  std::vector<EmulatedFormat> formats;    // the first is the driver's default
  int64_t phase_ns = 0;                   // first frame's capture time after STREAMON
  int64_t jitter_ns = 0;                  // capture times vary uniformly within ±jitter_ns
  int64_t delivery_delay_ns = 1'000'000;  // capture → buffer done (USB transfer)
  uint32_t seed = 1;                      // of the jitter
  bool huffman_tables = true;             // MJPEG frames carry DHT segments
  // Content: grey levels of the left and right halves of every frame (equal for a mono camera),
  // so tests can see which camera/half an image came from.
  int left_level = 64;
  int right_level = 192;

  // A camera offering MJPEG and YUYV at the given sizes.
  static EmulatedCameraSpec uvc(std::vector<std::pair<int, int>> sizes);
};

enum class Corruption {
  kTruncated,   // only the first half of the JPEG arrives (no EOI)
  kGarbage,     // the entropy-coded data is overwritten with noise
  kDriverError  // the driver flags the buffer V4L2_BUF_FLAG_ERROR (a USB payload error)
};

enum class EmulatorClock { kVirtual, kReal };

class V4l2Emulator : public Syscalls {
 public:
  explicit V4l2Emulator(int64_t start_ns = 1'000'000'000);
  explicit V4l2Emulator(EmulatorClock clock);
  ~V4l2Emulator() override;

  // Adds (plugs in) a camera at `path` (e.g. "/dev/video0").
  void add_camera(const std::string& path, EmulatedCameraSpec spec);

  // --- the clock (advance() throws std::logic_error on the real one)
  int64_t now_ns() const;
  void advance(int64_t ns);

  // --- faults (each applies to the node's current device)
  void unplug(const std::string& path);
  void replug(const std::string& path);
  // The camera stops producing frames (true) or resumes (false).
  void stop_frames(const std::string& path, bool stopped);
  // Adds `delta_ns` (negative: back in time) to every later timestamp.
  void jump_timestamps(const std::string& path, int64_t delta_ns);
  // The next `frames` frames repeat the last timestamp.
  void stall_timestamps(const std::string& path, int frames);
  // The next `calls` VIDIOC_DQBUF fail with EAGAIN although poll said ready.
  void eagain_storm(const std::string& path, int calls);
  void corrupt_frames(const std::string& path, Corruption kind, int frames);
  // The next `frames` frames have another size (YUYV: half the lines; MJPEG: half the width).
  void wrong_size_frames(const std::string& path, int frames);
  void set_huffman_tables(const std::string& path, bool present);

  // --- what happened, for tests
  struct Stats {
    uint64_t frames_produced = 0;
    uint64_t frames_lost_no_buffer = 0;
    int open_files = 0;
    int mappings = 0;
  };
  Stats stats(const std::string& path);  // brings the device up to the current time first
  int open_files() const;

  // --- Syscalls
  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) override;
  int munmap(void* addr, size_t length) override;
  int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override;
  int64_t monotonic_ns() override;
  std::vector<std::string> list_video_devices() override;

  struct Device;  // one plug-in lifetime of a camera (internal)

 private:
  struct Node;
  struct File {
    std::shared_ptr<Device> device;
    bool nonblocking = false;
  };
  struct Mapping {
    std::shared_ptr<Device> device;
    int index = 0;
    size_t length = 0;
  };

  Node& node(const std::string& path);
  const Node& node(const std::string& path) const;
  File* file(int fd);
  int ioctl_locked(int fd, File& f, unsigned long request, void* arg);
  // On the real clock, brings now_ns_ up to CLOCK_MONOTONIC; no-op on the virtual one.
  void sync_clock_locked() const;

  mutable std::mutex mutex_;
  std::condition_variable wake_;  // real clock: poll() waits on it; faults notify
  bool real_clock_ = false;
  mutable int64_t now_ns_;
  int next_fd_ = 100;
  std::map<std::string, std::unique_ptr<Node>> nodes_;
  std::map<int, File> files_;
  std::map<const void*, Mapping> mappings_;
};

}  // namespace ego3dpose::capture
