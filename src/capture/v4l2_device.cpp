#include <cctype>
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <fmt/format.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <ego3dpose/capture/syscalls.hpp>
#include <ego3dpose/capture/v4l2_device.hpp>

namespace ego3dpose::capture {

bool IoStatus::device_lost() const {
  // ENODEV: unplugged; EIO: the USB link broke; ENOENT/ENXIO: the node is not there (yet).
  return err == ENODEV || err == EIO || err == ENOENT || err == ENXIO;
}

std::string fourcc_to_string(uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    s[static_cast<size_t>(i)] = std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  return s;
}

uint32_t fourcc_from_name(const std::string& name) {
  std::string lower;
  for (char c : name)
    lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "mjpeg" || lower == "mjpg") return V4L2_PIX_FMT_MJPEG;
  if (lower == "yuyv" || lower == "yuy2") return V4L2_PIX_FMT_YUYV;
  return 0;
}

namespace {

int64_t period_ns(const v4l2_fract& timeperframe) {
  if (timeperframe.denominator == 0) return 0;
  return static_cast<int64_t>(timeperframe.numerator) * 1'000'000'000 / timeperframe.denominator;
}

}  // namespace

// --- DriverBufferLease

DriverBufferLease::DriverBufferLease(DriverBufferLease&& other) noexcept {
  *this = std::move(other);
}

DriverBufferLease& DriverBufferLease::operator=(DriverBufferLease&& other) noexcept {
  if (this != &other) {
    reset();
    device_ = other.device_;
    index_ = other.index_;
    data_ = other.data_;
    bytes_used_ = other.bytes_used_;
    timestamp_ns_ = other.timestamp_ns_;
    sequence_ = other.sequence_;
    flags_ = other.flags_;
    other.device_ = nullptr;
    other.index_ = -1;
  }
  return *this;
}

void DriverBufferLease::reset() {
  if (device_) {
    device_->requeue(index_);
    device_ = nullptr;
    index_ = -1;
    data_ = nullptr;
  }
}

// --- V4l2Device

V4l2Device::V4l2Device(Syscalls& sys) : sys_(sys) {}

V4l2Device::~V4l2Device() {
  close();
}

int V4l2Device::xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = sys_.ioctl(fd_, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

IoStatus V4l2Device::fail(const char* operation, int err) const {
  return {err, fmt::format("'{}' {}: {}", path_, operation, std::strerror(err))};
}

IoStatus V4l2Device::open(const std::string& path, bool require_capture) {
  close();
  path_ = path;
  fd_ = sys_.open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int err = errno;
    fd_ = -1;
    return fail("open", err);
  }
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0) {
    const IoStatus status = fail("VIDIOC_QUERYCAP", errno);
    close();
    return status;
  }
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (require_capture && (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING))) {
    // A UVC camera's second node is a metadata node: the wrong one to open.
    IoStatus status{EINVAL, fmt::format("'{}' is not a video capture device with streaming I/O "
                                        "(device_caps 0x{:08x}; a metadata node?)",
                                        path_, caps)};
    close();
    return status;
  }
  return {};
}

IoStatus V4l2Device::query(DeviceInfo& info) {
  info = DeviceInfo{};
  info.path = path_;
  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0) return fail("VIDIOC_QUERYCAP", errno);
  info.driver = reinterpret_cast<const char*>(cap.driver);
  info.card = reinterpret_cast<const char*>(cap.card);
  info.bus_info = reinterpret_cast<const char*>(cap.bus_info);
  info.device_caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  info.video_capture = (info.device_caps & V4L2_CAP_VIDEO_CAPTURE) != 0;
  info.streaming = (info.device_caps & V4L2_CAP_STREAMING) != 0;
  if (!info.video_capture) return {};
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(VIDIOC_ENUM_FMT, &desc) < 0) {
      if (errno == EINVAL) break;  // the end of the list
      return fail("VIDIOC_ENUM_FMT", errno);
    }
    FormatInfo format;
    format.fourcc = desc.pixelformat;
    format.description = reinterpret_cast<const char*>(desc.description);
    format.compressed = (desc.flags & V4L2_FMT_FLAG_COMPRESSED) != 0;
    for (uint32_t j = 0;; ++j) {
      v4l2_frmsizeenum size{};
      size.index = j;
      size.pixel_format = desc.pixelformat;
      if (xioctl(VIDIOC_ENUM_FRAMESIZES, &size) < 0) {
        if (errno == EINVAL) break;
        return fail("VIDIOC_ENUM_FRAMESIZES", errno);
      }
      FrameSizeInfo s;
      if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        s.width = static_cast<int>(size.discrete.width);
        s.height = static_cast<int>(size.discrete.height);
      } else {  // stepwise/continuous: report the largest
        s.width = static_cast<int>(size.stepwise.max_width);
        s.height = static_cast<int>(size.stepwise.max_height);
      }
      for (uint32_t k = 0;; ++k) {
        v4l2_frmivalenum interval{};
        interval.index = k;
        interval.pixel_format = desc.pixelformat;
        interval.width = static_cast<uint32_t>(s.width);
        interval.height = static_cast<uint32_t>(s.height);
        if (xioctl(VIDIOC_ENUM_FRAMEINTERVALS, &interval) < 0) break;  // optional for drivers
        if (interval.type != V4L2_FRMIVAL_TYPE_DISCRETE) break;
        if (interval.discrete.numerator > 0) {
          s.fps.push_back(static_cast<double>(interval.discrete.denominator) /
                          interval.discrete.numerator);
        }
      }
      format.sizes.push_back(std::move(s));
      if (size.type != V4L2_FRMSIZE_TYPE_DISCRETE) break;
    }
    info.formats.push_back(std::move(format));
  }
  return {};
}

IoStatus V4l2Device::negotiate(uint32_t fourcc, int width, int height, double fps) {
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.pixelformat = fourcc;
  f.fmt.pix.width = static_cast<uint32_t>(width);
  f.fmt.pix.height = static_cast<uint32_t>(height);
  f.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(VIDIOC_S_FMT, &f) < 0) return fail("VIDIOC_S_FMT", errno);
  // Drivers adjust rather than refuse: check what we got.
  if (f.fmt.pix.pixelformat != fourcc || static_cast<int>(f.fmt.pix.width) != width ||
      static_cast<int>(f.fmt.pix.height) != height) {
    return {EINVAL, fmt::format("'{}' VIDIOC_S_FMT: asked for {} {}x{}, the driver offers {} {}x{} "
                                "(see `ego3dpose probe`)",
                                path_, fourcc_to_string(fourcc), width, height,
                                fourcc_to_string(f.fmt.pix.pixelformat), f.fmt.pix.width,
                                f.fmt.pix.height)};
  }
  format_.fourcc = fourcc;
  format_.width = width;
  format_.height = height;
  format_.bytes_per_line = f.fmt.pix.bytesperline;
  format_.size_image = f.fmt.pix.sizeimage;

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  bool have_rate = false;
  if (fps > 0) {
    // timeperframe as a fraction with 1/1000 frame resolution (30 → 1000/30000).
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(fps * 1000.0 + 0.5);
    if (xioctl(VIDIOC_S_PARM, &parm) == 0) {
      have_rate = true;
    } else if (errno != ENOTTY && errno != EINVAL) {
      return fail("VIDIOC_S_PARM", errno);
    }
  }
  if (!have_rate) {
    // Drivers without frame-rate control (some loopback and capture cards) lack S_PARM.
    parm = v4l2_streamparm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(VIDIOC_G_PARM, &parm) < 0) parm.parm.capture.timeperframe = {0, 0};
  }
  format_.frame_period_ns = period_ns(parm.parm.capture.timeperframe);
  if (format_.frame_period_ns <= 0 && fps > 0) {
    format_.frame_period_ns = static_cast<int64_t>(1e9 / fps);
  }
  return {};
}

IoStatus V4l2Device::start_streaming(int buffer_count) {
  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(buffer_count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &req) < 0) return fail("VIDIOC_REQBUFS", errno);
  if (req.count < 2)
    return {ENOMEM, fmt::format("'{}' VIDIOC_REQBUFS: only {} buffers", path_, req.count)};
  buffers_.assign(req.count, Mapping{});
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = i;
    if (xioctl(VIDIOC_QUERYBUF, &buf) < 0) return fail("VIDIOC_QUERYBUF", errno);
    void* address = sys_.mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                              static_cast<off_t>(buf.m.offset));
    if (address == MAP_FAILED) return fail("mmap", errno);
    buffers_[i] = {address, buf.length};
  }
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = i;
    if (xioctl(VIDIOC_QBUF, &buf) < 0) return fail("VIDIOC_QBUF", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(VIDIOC_STREAMON, &type) < 0) return fail("VIDIOC_STREAMON", errno);
  streaming_ = true;
  requeue_errno_ = 0;
  return {};
}

IoStatus V4l2Device::dequeue(DriverBufferLease& out) {
  out.reset();
  if (requeue_errno_ != 0) return take_requeue_error();
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_DQBUF, &buf) < 0) {
    const int err = errno;
    if (err == EAGAIN) return {EAGAIN, {}};  // expected: nothing ready (no message, no allocation)
    return fail("VIDIOC_DQBUF", err);
  }
  if (buf.index >= buffers_.size())
    return {EINVAL, fmt::format("'{}' VIDIOC_DQBUF: index {} out of range", path_, buf.index)};
  out.device_ = this;
  out.index_ = static_cast<int>(buf.index);
  out.data_ = static_cast<const uint8_t*>(buffers_[buf.index].address);
  out.bytes_used_ = buf.bytesused;
  out.flags_ = buf.flags;
  out.sequence_ = buf.sequence;
  out.timestamp_ns_ = static_cast<int64_t>(buf.timestamp.tv_sec) * 1'000'000'000 +
                      static_cast<int64_t>(buf.timestamp.tv_usec) * 1000;
  ++leases_out_;
  return {};
}

void V4l2Device::requeue(int index) {
  --leases_out_;
  if (!streaming_ || fd_ < 0) return;
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  buf.index = static_cast<uint32_t>(index);
  if (xioctl(VIDIOC_QBUF, &buf) < 0 && requeue_errno_ == 0) requeue_errno_ = errno;
}

IoStatus V4l2Device::take_requeue_error() {
  if (requeue_errno_ == 0) return {};
  const int err = requeue_errno_;
  requeue_errno_ = 0;
  return fail("VIDIOC_QBUF", err);
}

void V4l2Device::close() {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (Mapping& m : buffers_) {
    if (m.address) sys_.munmap(m.address, m.length);
  }
  if (!buffers_.empty()) {
    v4l2_requestbuffers req{};
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    xioctl(VIDIOC_REQBUFS, &req);  // count 0: free the driver's buffers
  }
  buffers_.clear();
  sys_.close(fd_);
  fd_ = -1;
  requeue_errno_ = 0;
}

}  // namespace ego3dpose::capture
