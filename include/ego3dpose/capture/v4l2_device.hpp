#pragma once
// One V4L2 video-capture node in MMAP streaming mode, through the Syscalls boundary: open and
// check capabilities, negotiate format/size/rate, map the driver's buffers, stream, and hand
// out filled buffers as leases that re-queue themselves.
//
// Errors are values (IoStatus) carrying errno and a message that names the device, the
// operation and the error: "'/dev/video2' VIDIOC_DQBUF: No such device".

#include <cstdint>
#include <string>
#include <vector>

namespace ego3dpose::capture {

class Syscalls;
class V4l2Device;

struct IoStatus {
  int err = 0;          // errno of the failing call (EINVAL for a negotiation mismatch)
  std::string message;  // empty when ok
  bool ok() const { return err == 0; }
  // The device is gone (unplugged, or its USB link broke): retry later rather than give up.
  bool device_lost() const;
};

std::string fourcc_to_string(uint32_t fourcc);
// "MJPG"/"mjpeg" → V4L2_PIX_FMT_MJPEG, "YUYV"/"yuyv" → V4L2_PIX_FMT_YUYV; 0 when unknown.
uint32_t fourcc_from_name(const std::string& name);

struct FrameSizeInfo {
  int width = 0;
  int height = 0;
  std::vector<double> fps;  // discrete rates the driver lists (empty when it lists none)
};
struct FormatInfo {
  uint32_t fourcc = 0;
  std::string description;
  bool compressed = false;
  std::vector<FrameSizeInfo> sizes;
};
struct DeviceInfo {
  std::string path;
  std::string driver;
  std::string card;
  std::string bus_info;
  uint32_t device_caps = 0;
  bool video_capture = false;
  bool streaming = false;
  std::vector<FormatInfo> formats;
};

struct NegotiatedFormat {
  uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  uint32_t bytes_per_line = 0;
  uint32_t size_image = 0;
  int64_t frame_period_ns = 0;  // from the driver's timeperframe after S_PARM
};

// A dequeued driver buffer. Move-only; its destructor queues the buffer back to the driver
// (VIDIOC_QBUF), so a frame can never be lost to the driver by forgetting it. A failed re-queue
// (the device vanished) is remembered by the device and reported by its next call.
// Thread contract: used on the capture thread; must not outlive the streaming session.
class DriverBufferLease {
 public:
  DriverBufferLease() = default;
  DriverBufferLease(DriverBufferLease&& other) noexcept;
  DriverBufferLease& operator=(DriverBufferLease&& other) noexcept;
  DriverBufferLease(const DriverBufferLease&) = delete;
  DriverBufferLease& operator=(const DriverBufferLease&) = delete;
  ~DriverBufferLease() { reset(); }

  explicit operator bool() const { return device_ != nullptr; }
  const uint8_t* data() const { return data_; }
  uint32_t bytes_used() const { return bytes_used_; }
  int64_t timestamp_ns() const { return timestamp_ns_; }
  uint32_t sequence() const { return sequence_; }
  uint32_t flags() const { return flags_; }
  int index() const { return index_; }
  void reset();

 private:
  friend class V4l2Device;
  V4l2Device* device_ = nullptr;
  int index_ = -1;
  const uint8_t* data_ = nullptr;
  uint32_t bytes_used_ = 0;
  int64_t timestamp_ns_ = 0;
  uint32_t sequence_ = 0;
  uint32_t flags_ = 0;
};

// Thread contract: thread-bound (the capture thread).
class V4l2Device {
 public:
  explicit V4l2Device(Syscalls& sys);
  ~V4l2Device();
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;

  // Opens non-blocking and (unless told otherwise) checks VIDEO_CAPTURE and STREAMING in the
  // device caps (EINVAL when missing: a metadata node, an output device).
  IoStatus open(const std::string& path, bool require_capture = true);
  // Everything VIDIOC_QUERYCAP / ENUM_FMT / ENUM_FRAMESIZES / ENUM_FRAMEINTERVALS report.
  IoStatus query(DeviceInfo& info);
  // S_FMT then S_PARM; fails (EINVAL) if the driver substitutes another format or size.
  // `fps` <= 0 keeps the driver's rate.
  IoStatus negotiate(uint32_t fourcc, int width, int height, double fps);
  // REQBUFS (MMAP), QUERYBUF + mmap each, QBUF all, STREAMON.
  IoStatus start_streaming(int buffer_count);
  // One filled buffer: ok with a lease, or err == EAGAIN when none is ready.
  IoStatus dequeue(DriverBufferLease& out);
  // STREAMOFF, munmap, REQBUFS 0, close. Never fails (errors after an unplug are expected).
  // Every DriverBufferLease must be gone first.
  void close();

  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  const NegotiatedFormat& format() const { return format_; }
  int buffer_count() const { return static_cast<int>(buffers_.size()); }
  // The error of a re-queue done by a lease destructor, cleared when read.
  IoStatus take_requeue_error();

  IoStatus fail(const char* operation, int err) const;

 private:
  friend class DriverBufferLease;
  void requeue(int index);
  int xioctl(unsigned long request, void* arg);

  struct Mapping {
    void* address = nullptr;
    size_t length = 0;
  };
  Syscalls& sys_;
  std::string path_;
  int fd_ = -1;
  bool streaming_ = false;
  int leases_out_ = 0;
  int requeue_errno_ = 0;
  NegotiatedFormat format_;
  std::vector<Mapping> buffers_;
};

}  // namespace ego3dpose::capture
