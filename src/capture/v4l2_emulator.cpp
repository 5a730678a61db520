#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <opencv2/core.hpp>
#include <sys/mman.h>
#include <time.h>

#include <ego3dpose/capture/mjpeg.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/core/clock.hpp>

namespace ego3dpose::capture {
namespace {

constexpr size_t kPage = 4096;
constexpr uint32_t kMinBuffers = 2;
constexpr uint32_t kMaxBuffers = 32;  // VB2_MAX_FRAME
constexpr int64_t kNever = INT64_MAX;

size_t page_round(size_t n) {
  return (n + kPage - 1) / kPage * kPage;
}

// Deterministic jitter in [-1, 1] for frame k (a small integer hash; no global state).
double unit_noise(uint32_t seed, uint64_t k) {
  uint64_t x = (static_cast<uint64_t>(seed) << 32) ^ (k * 0x9E3779B97F4A7C15ull);
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdull;
  x ^= x >> 33;
  return static_cast<double>(x % 2000001) / 1000000.0 - 1.0;
}

void copy_string(uint8_t* dst, size_t capacity, const std::string& s) {
  std::memset(dst, 0, capacity);
  std::memcpy(dst, s.data(), std::min(capacity - 1, s.size()));
}

int fail(int err) {
  errno = err;
  return -1;
}

}  // namespace

EmulatedCameraSpec EmulatedCameraSpec::uvc(std::vector<std::pair<int, int>> sizes) {
  EmulatedCameraSpec spec;
  spec.formats.push_back({V4L2_PIX_FMT_MJPEG, sizes, {30, 15}});
  spec.formats.push_back({V4L2_PIX_FMT_YUYV, sizes, {30, 15}});
  return spec;
}

struct V4l2Emulator::Device {
  enum class State { kDequeued, kQueued, kDone };
  struct Buffer {
    std::unique_ptr<uint8_t[]> memory;
    size_t length = 0;
    State state = State::kDequeued;
    uint32_t bytes_used = 0;
    uint32_t sequence = 0;
    int64_t timestamp_ns = 0;
    int mapped = 0;
    bool error = false;
  };

  explicit Device(const EmulatedCameraSpec& s) : spec(s) {
    if (spec.formats.empty() || spec.formats[0].sizes.empty()) {
      throw std::invalid_argument("EmulatedCameraSpec: needs at least one format with a size");
    }
    set_format(spec.formats[0], spec.formats[0].sizes[0]);
    const int fps = spec.formats[0].fps.empty() ? 30 : spec.formats[0].fps[0];
    timeperframe = {1, static_cast<uint32_t>(fps)};
  }

  void set_format(const EmulatedFormat& f, std::pair<int, int> size) {
    fourcc = f.fourcc;
    width = size.first;
    height = size.second;
    if (fourcc == V4L2_PIX_FMT_YUYV) {
      bytes_per_line = static_cast<uint32_t>(width * 2);
      size_image = bytes_per_line * static_cast<uint32_t>(height);
    } else {  // compressed: the worst case the encoder can produce
      bytes_per_line = 0;
      size_image = static_cast<uint32_t>(
          std::max(MjpegEncoder::max_size(width, height), static_cast<size_t>(width * height * 2)));
    }
  }

  const EmulatedFormat* find_format(uint32_t pixel_format) const {
    for (const EmulatedFormat& f : spec.formats) {
      if (f.fourcc == pixel_format) return &f;
    }
    return nullptr;
  }

  int64_t period_ns() const {
    return static_cast<int64_t>(timeperframe.numerator) * 1'000'000'000 / timeperframe.denominator;
  }
  int64_t capture_time(uint64_t k) const {
    int64_t t = stream_start_ns + spec.phase_ns + static_cast<int64_t>(k) * period_ns();
    if (spec.jitter_ns > 0) {
      t += static_cast<int64_t>(unit_noise(spec.seed, k) * static_cast<double>(spec.jitter_ns));
    }
    return t;
  }
  int64_t ready_time(uint64_t k) const { return capture_time(k) + spec.delivery_delay_ns; }

  // Builds the content once per stream: no work per frame beyond encoding.
  void prepare_content() {
    pattern.create(height, width, CV_8UC3);
    const int half = width / 2;
    pattern.colRange(0, half).setTo(cv::Scalar::all(spec.left_level));
    pattern.colRange(half, width).setTo(cv::Scalar::all(spec.right_level));
    if (fourcc == V4L2_PIX_FMT_YUYV) {
      yuyv.assign(size_image, 0);
      for (int y = 0; y < height; ++y) {
        uint8_t* row = yuyv.data() + static_cast<size_t>(y) * bytes_per_line;
        for (int x = 0; x < width; ++x) {
          const int level = x < half ? spec.left_level : spec.right_level;
          // BT.601 limited range, which OpenCV's YUV2BGR_YUYV inverts.
          row[2 * x] = static_cast<uint8_t>(16 + level * 219 / 255);
          row[2 * x + 1] = 128;
        }
      }
    } else {
      if (!encoder) encoder = std::make_unique<MjpegEncoder>();
      jpeg.assign(MjpegEncoder::max_size(width, height), 0);
      stripped.assign(jpeg.size(), 0);
    }
  }

  void produce(uint64_t k) {
    int64_t timestamp = capture_time(k) + timestamp_offset_ns;
    if (stall_frames > 0) {
      --stall_frames;
      timestamp = last_timestamp_ns;
    }
    last_timestamp_ns = timestamp;
    const uint32_t seq = sequence++;
    if (queued.empty()) {
      ++frames_lost;  // the driver had no buffer: the frame is gone, the sequence moves on
      return;
    }
    const int index = queued.front();
    queued.erase(queued.begin());
    Buffer& b = buffers[static_cast<size_t>(index)];
    b.error = false;
    if (corrupt_frames > 0 && corruption == Corruption::kDriverError) {
      --corrupt_frames;
      b.error = true;
    }
    const bool wrong = wrong_size_frames > 0;
    if (wrong) --wrong_size_frames;
    if (fourcc == V4L2_PIX_FMT_YUYV) {
      std::memcpy(b.memory.get(), yuyv.data(), size_image);
      b.bytes_used = wrong ? size_image / 2 : size_image;
    } else {
      const cv::Mat source = wrong ? pattern.colRange(0, width / 2) : pattern;
      size_t n = encoder->encode(source, 85, jpeg.data(), jpeg.size());
      const uint8_t* data = jpeg.data();
      if (!spec.huffman_tables) {
        n = strip_huffman_tables(jpeg.data(), n, stripped.data());
        data = stripped.data();
      }
      n = std::min(n, b.length);
      std::memcpy(b.memory.get(), data, n);
      if (corrupt_frames > 0 && corruption != Corruption::kDriverError) {
        --corrupt_frames;
        if (corruption == Corruption::kTruncated) {
          n /= 2;
        } else {
          // Noise over the middle of the scan, ended by a premature EOI: the decoder runs out of
          // entropy data before the last MCU, as with a USB packet lost mid-frame.
          uint8_t* p = b.memory.get();
          for (size_t i = n / 2; i + 4 < n * 3 / 4; ++i) {
            p[i] = static_cast<uint8_t>((unit_noise(spec.seed, i + k) + 1.0) * 100.0);
          }
          p[n * 3 / 4 - 2] = 0xFF;
          p[n * 3 / 4 - 1] = 0xD9;
        }
      }
      b.bytes_used = static_cast<uint32_t>(n);
    }
    b.sequence = seq;
    b.timestamp_ns = timestamp;
    b.state = State::kDone;
    done.push_back(index);
    ++frames_produced;
  }

  // Produces every frame due by `now`.
  void advance(int64_t now) {
    while (streaming && present && ready_time(frame_index) <= now) {
      if (!stopped) produce(frame_index);
      ++frame_index;
    }
  }

  // When the next buffer will be done (kNever if none can be).
  int64_t next_ready(int64_t now) const {
    if (!present || !streaming) return kNever;
    if (!done.empty()) return now;
    if (queued.empty() || stopped) return kNever;
    return std::max(now, ready_time(frame_index));
  }

  void stream_off() {
    streaming = false;
    for (Buffer& b : buffers)
      b.state = State::kDequeued;
    queued.clear();
    done.clear();
  }

  bool any_mapped() const {
    return std::any_of(buffers.begin(), buffers.end(),
                       [](const Buffer& b) { return b.mapped > 0; });
  }

  EmulatedCameraSpec spec;
  bool present = true;
  uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  uint32_t bytes_per_line = 0;
  uint32_t size_image = 0;
  v4l2_fract timeperframe{1, 30};
  int owner_fd = -1;
  std::vector<Buffer> buffers;
  std::vector<int> queued;  // QBUF order; capacity reserved at REQBUFS
  std::vector<int> done;
  bool streaming = false;
  int64_t stream_start_ns = 0;
  uint64_t frame_index = 0;
  uint32_t sequence = 0;
  int64_t last_timestamp_ns = 0;
  // faults
  bool stopped = false;
  int64_t timestamp_offset_ns = 0;
  int stall_frames = 0;
  int eagain_calls = 0;
  Corruption corruption = Corruption::kTruncated;
  int corrupt_frames = 0;
  int wrong_size_frames = 0;
  // content
  cv::Mat pattern;
  std::vector<uint8_t> yuyv;
  std::vector<uint8_t> jpeg;
  std::vector<uint8_t> stripped;
  std::unique_ptr<MjpegEncoder> encoder;
  uint64_t frames_produced = 0;
  uint64_t frames_lost = 0;
};

struct V4l2Emulator::Node {
  EmulatedCameraSpec spec;
  std::shared_ptr<Device> current;  // null while unplugged
  uint64_t produced_before = 0;     // by earlier plug-in lifetimes
  uint64_t lost_before = 0;
};

V4l2Emulator::V4l2Emulator(int64_t start_ns) : now_ns_(start_ns) {}
V4l2Emulator::V4l2Emulator(EmulatorClock clock)
    : real_clock_(clock == EmulatorClock::kReal), now_ns_(real_clock_ ? monotonic_now_ns() : 0) {}
V4l2Emulator::~V4l2Emulator() = default;

void V4l2Emulator::add_camera(const std::string& path, EmulatedCameraSpec spec) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  auto n = std::make_unique<Node>();
  n->spec = spec;
  n->current = std::make_shared<Device>(spec);
  nodes_[path] = std::move(n);
}

V4l2Emulator::Node& V4l2Emulator::node(const std::string& path) {
  auto it = nodes_.find(path);
  if (it == nodes_.end()) throw std::invalid_argument("V4l2Emulator: no camera at " + path);
  return *it->second;
}
const V4l2Emulator::Node& V4l2Emulator::node(const std::string& path) const {
  auto it = nodes_.find(path);
  if (it == nodes_.end()) throw std::invalid_argument("V4l2Emulator: no camera at " + path);
  return *it->second;
}

V4l2Emulator::File* V4l2Emulator::file(int fd) {
  auto it = files_.find(fd);
  return it == files_.end() ? nullptr : &it->second;
}

int64_t V4l2Emulator::now_ns() const {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  return now_ns_;
}

void V4l2Emulator::advance(int64_t ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (real_clock_) throw std::logic_error("V4l2Emulator: the real clock cannot be advanced");
  now_ns_ += std::max<int64_t>(0, ns);
}

int64_t V4l2Emulator::monotonic_ns() {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  return now_ns_;
}

// --- faults

void V4l2Emulator::unplug(const std::string& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  Node& n = node(path);
  if (!n.current) return;
  n.current->advance(now_ns_);
  n.current->present = false;  // open files and mappings keep the old device alive
  n.produced_before += n.current->frames_produced;
  n.lost_before += n.current->frames_lost;
  n.current.reset();
  wake_.notify_all();  // a waiting poll() sees POLLHUP now, as with a real unplug
}

void V4l2Emulator::replug(const std::string& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  Node& n = node(path);
  if (!n.current) n.current = std::make_shared<Device>(n.spec);
  wake_.notify_all();
}

#define EGO3DPOSE_WITH_DEVICE(path)         \
  std::lock_guard<std::mutex> lock(mutex_); \
  sync_clock_locked();                      \
  Node& n = node(path);                     \
  if (!n.current) return;                   \
  Device& d = *n.current;                   \
  d.advance(now_ns_)

void V4l2Emulator::stop_frames(const std::string& path, bool stopped) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.stopped = stopped;
}
void V4l2Emulator::jump_timestamps(const std::string& path, int64_t delta_ns) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.timestamp_offset_ns += delta_ns;
}
void V4l2Emulator::stall_timestamps(const std::string& path, int frames) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.stall_frames += frames;
}
void V4l2Emulator::eagain_storm(const std::string& path, int calls) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.eagain_calls += calls;
}
void V4l2Emulator::corrupt_frames(const std::string& path, Corruption kind, int frames) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.corruption = kind;
  d.corrupt_frames += frames;
}
void V4l2Emulator::wrong_size_frames(const std::string& path, int frames) {
  EGO3DPOSE_WITH_DEVICE(path);
  d.wrong_size_frames += frames;
}
void V4l2Emulator::set_huffman_tables(const std::string& path, bool present) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  Node& n = node(path);
  n.spec.huffman_tables = present;
  if (n.current) n.current->spec.huffman_tables = present;
}
#undef EGO3DPOSE_WITH_DEVICE

V4l2Emulator::Stats V4l2Emulator::stats(const std::string& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  Node& n = node(path);
  if (n.current) n.current->advance(now_ns_);
  Stats s;
  s.frames_produced = n.produced_before + (n.current ? n.current->frames_produced : 0);
  s.frames_lost_no_buffer = n.lost_before + (n.current ? n.current->frames_lost : 0);
  for (const auto& [fd, f] : files_) {
    if (f.device == n.current || (!n.current && !f.device->present)) ++s.open_files;
  }
  for (const auto& [address, m] : mappings_) {
    if (m.device == n.current || (!n.current && !m.device->present)) ++s.mappings;
  }
  return s;
}

int V4l2Emulator::open_files() const {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  return static_cast<int>(files_.size());
}

std::vector<std::string> V4l2Emulator::list_video_devices() {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  std::vector<std::string> paths;
  for (const auto& [path, n] : nodes_) {
    if (n->current) paths.push_back(path);
  }
  return paths;
}

// --- syscalls

int V4l2Emulator::open(const char* path, int flags) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  auto it = nodes_.find(path);
  // udev removes the node of an unplugged camera.
  if (it == nodes_.end() || !it->second->current) return fail(ENOENT);
  const int fd = next_fd_++;
  files_[fd] = File{it->second->current, (flags & O_NONBLOCK) != 0};
  return fd;
}

int V4l2Emulator::close(int fd) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  File* f = file(fd);
  if (!f) return fail(EBADF);
  Device& d = *f->device;
  if (d.owner_fd == fd) {
    // vb2_queue_release: streaming stops and the queue is free; memory stays while mapped.
    d.stream_off();
    d.owner_fd = -1;
    if (!d.any_mapped()) d.buffers.clear();
  }
  files_.erase(fd);
  return 0;
}

void* V4l2Emulator::mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  (void)addr;
  (void)prot;
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  File* f = file(fd);
  if (!f) {
    errno = EBADF;
    return MAP_FAILED;
  }
  Device& d = *f->device;
  if (!d.present) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  if (!(flags & MAP_SHARED) || d.buffers.empty()) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  const size_t stride = page_round(d.buffers[0].length);
  const auto index = static_cast<size_t>(offset) / stride;
  if (static_cast<size_t>(offset) % stride != 0 || index >= d.buffers.size() ||
      length > d.buffers[index].length) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  Device::Buffer& b = d.buffers[index];
  ++b.mapped;
  mappings_.emplace(b.memory.get(), Mapping{f->device, static_cast<int>(index), length});
  return b.memory.get();
}

int V4l2Emulator::munmap(void* addr, size_t length) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  auto it = mappings_.find(addr);
  if (it == mappings_.end() || it->second.length != length) return fail(EINVAL);
  Device& d = *it->second.device;
  --d.buffers[static_cast<size_t>(it->second.index)].mapped;
  mappings_.erase(it);
  if (d.owner_fd < 0 && !d.any_mapped()) d.buffers.clear();
  return 0;
}

void V4l2Emulator::sync_clock_locked() const {
  if (real_clock_) now_ns_ = std::max(now_ns_, monotonic_now_ns());
}

int V4l2Emulator::poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mutex_);
  sync_clock_locked();
  const int64_t deadline =
      timeout_ms < 0 ? kNever : now_ns_ + static_cast<int64_t>(timeout_ms) * 1'000'000;
  for (;;) {
    int ready = 0;
    int64_t next_event = kNever;
    for (nfds_t i = 0; i < nfds; ++i) {
      fds[i].revents = 0;
      File* f = file(fds[i].fd);
      if (!f) {
        fds[i].revents = POLLNVAL;
      } else {
        Device& d = *f->device;
        d.advance(now_ns_);
        if (!d.present) {
          fds[i].revents = POLLERR | POLLHUP;
        } else if (!d.streaming || d.owner_fd != fds[i].fd) {
          fds[i].revents = POLLERR;  // vb2: polling a queue that is not streaming
        } else if (!d.done.empty()) {
          fds[i].revents = static_cast<short>(fds[i].events & (POLLIN | POLLRDNORM));
        } else {
          next_event = std::min(next_event, d.next_ready(now_ns_));
        }
      }
      if (fds[i].revents) ++ready;
    }
    if (ready > 0) return ready;
    if (real_clock_) {
      if (now_ns_ >= deadline) return 0;
      // Bounded, so a wait never outlives a missed notification by long.
      const int64_t wake = std::min({next_event, deadline, now_ns_ + 100'000'000});
      wake_.wait_for(lock, std::chrono::nanoseconds(wake - now_ns_));
      sync_clock_locked();
      continue;
    }
    if (next_event == kNever && deadline == kNever) {
      // A real poll would block for ever here; an emulation cannot, so it says "interrupted".
      return fail(EINTR);
    }
    if (next_event > deadline) {
      now_ns_ = deadline;
      return 0;
    }
    now_ns_ = next_event;  // jump to the next frame instead of sleeping
  }
}

int V4l2Emulator::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard<std::mutex> lock(mutex_);
  sync_clock_locked();
  File* f = file(fd);
  if (!f) return fail(EBADF);
  if (!f->device->present) return fail(ENODEV);
  return ioctl_locked(fd, *f, request, arg);
}

int V4l2Emulator::ioctl_locked(int fd, File& f, unsigned long request, void* arg) {
  Device& d = *f.device;
  d.advance(now_ns_);
  const auto owned_by_other = [&] { return d.owner_fd >= 0 && d.owner_fd != fd; };
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof(*cap));
      copy_string(cap->driver, sizeof(cap->driver), d.spec.driver);
      copy_string(cap->card, sizeof(cap->card), d.spec.card);
      copy_string(cap->bus_info, sizeof(cap->bus_info), d.spec.bus_info);
      cap->version = 0x060100;
      cap->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS | V4L2_CAP_META_CAPTURE;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= d.spec.formats.size()) {
        return fail(EINVAL);
      }
      const EmulatedFormat& fm = d.spec.formats[desc->index];
      const uint32_t index = desc->index;
      std::memset(desc, 0, sizeof(*desc));
      desc->index = index;
      desc->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      desc->pixelformat = fm.fourcc;
      const bool mjpeg = fm.fourcc == V4L2_PIX_FMT_MJPEG;
      desc->flags = mjpeg ? V4L2_FMT_FLAG_COMPRESSED : 0;
      copy_string(desc->description, sizeof(desc->description),
                  mjpeg ? "Motion-JPEG" : "YUYV 4:2:2");
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* size = static_cast<v4l2_frmsizeenum*>(arg);
      const EmulatedFormat* fm = d.find_format(size->pixel_format);
      if (!fm || size->index >= fm->sizes.size()) return fail(EINVAL);
      size->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      size->discrete.width = static_cast<uint32_t>(fm->sizes[size->index].first);
      size->discrete.height = static_cast<uint32_t>(fm->sizes[size->index].second);
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* interval = static_cast<v4l2_frmivalenum*>(arg);
      const EmulatedFormat* fm = d.find_format(interval->pixel_format);
      if (!fm || interval->index >= fm->fps.size()) return fail(EINVAL);
      const std::pair<int, int> wanted{static_cast<int>(interval->width),
                                       static_cast<int>(interval->height)};
      if (std::find(fm->sizes.begin(), fm->sizes.end(), wanted) == fm->sizes.end()) {
        return fail(EINVAL);
      }
      interval->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      interval->discrete = {1, static_cast<uint32_t>(fm->fps[interval->index])};
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
      auto* fmt = static_cast<v4l2_format*>(arg);
      if (fmt->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request != VIDIOC_G_FMT) {
        if (request == VIDIOC_S_FMT && (owned_by_other() || !d.buffers.empty())) return fail(EBUSY);
        // Like uvcvideo: an unknown format becomes the default one, a size the nearest offered.
        const EmulatedFormat* fm = d.find_format(fmt->fmt.pix.pixelformat);
        if (!fm) fm = &d.spec.formats[0];
        std::pair<int, int> best = fm->sizes[0];
        long best_distance = LONG_MAX;
        for (const auto& s : fm->sizes) {
          const long distance = std::labs(s.first - static_cast<long>(fmt->fmt.pix.width)) +
                                std::labs(s.second - static_cast<long>(fmt->fmt.pix.height));
          if (distance < best_distance) {
            best_distance = distance;
            best = s;
          }
        }
        if (request == VIDIOC_TRY_FMT) {
          Device probe(d.spec);
          probe.set_format(*fm, best);
          fmt->fmt.pix.pixelformat = probe.fourcc;
          fmt->fmt.pix.width = static_cast<uint32_t>(probe.width);
          fmt->fmt.pix.height = static_cast<uint32_t>(probe.height);
          fmt->fmt.pix.bytesperline = probe.bytes_per_line;
          fmt->fmt.pix.sizeimage = probe.size_image;
          fmt->fmt.pix.field = V4L2_FIELD_NONE;
          return 0;
        }
        d.set_format(*fm, best);
      }
      std::memset(&fmt->fmt.pix, 0, sizeof(fmt->fmt.pix));
      fmt->fmt.pix.pixelformat = d.fourcc;
      fmt->fmt.pix.width = static_cast<uint32_t>(d.width);
      fmt->fmt.pix.height = static_cast<uint32_t>(d.height);
      fmt->fmt.pix.bytesperline = d.bytes_per_line;
      fmt->fmt.pix.sizeimage = d.size_image;
      fmt->fmt.pix.field = V4L2_FIELD_NONE;
      fmt->fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_S_PARM) {
        if (d.streaming) return fail(EBUSY);  // uvcvideo refuses a rate change while streaming
        const v4l2_fract want = parm->parm.capture.timeperframe;
        const EmulatedFormat* fm = d.find_format(d.fourcc);
        if (want.numerator > 0 && want.denominator > 0 && fm && !fm->fps.empty()) {
          const double wanted_fps = static_cast<double>(want.denominator) / want.numerator;
          int best = fm->fps[0];
          for (int fps : fm->fps) {
            if (std::abs(fps - wanted_fps) < std::abs(best - wanted_fps)) best = fps;
          }
          d.timeperframe = {1, static_cast<uint32_t>(best)};
        }
      }
      std::memset(&parm->parm, 0, sizeof(parm->parm));
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe = d.timeperframe;
      parm->parm.capture.readbuffers = 0;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* req = static_cast<v4l2_requestbuffers*>(arg);
      if (req->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || req->memory != V4L2_MEMORY_MMAP) {
        return fail(EINVAL);
      }
      if (owned_by_other() || d.streaming || d.any_mapped()) return fail(EBUSY);
      d.buffers.clear();
      d.queued.clear();
      d.done.clear();
      if (req->count == 0) {
        d.owner_fd = -1;
        return 0;
      }
      req->count = std::clamp(req->count, kMinBuffers, kMaxBuffers);
      d.buffers.resize(req->count);
      for (Device::Buffer& b : d.buffers) {
        b.length = d.size_image;
        b.memory = std::make_unique<uint8_t[]>(page_round(b.length));
      }
      d.queued.reserve(req->count);
      d.done.reserve(req->count);
      d.owner_fd = fd;
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF:
    case VIDIOC_DQBUF: {
      auto* buf = static_cast<v4l2_buffer*>(arg);
      if (buf->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buf->memory != V4L2_MEMORY_MMAP) {
        return fail(EINVAL);
      }
      if (request != VIDIOC_QUERYBUF && owned_by_other()) return fail(EBUSY);
      if (request == VIDIOC_DQBUF) {
        if (!d.streaming) return fail(EINVAL);
        if (d.eagain_calls > 0) {
          --d.eagain_calls;
          return fail(EAGAIN);
        }
        if (d.done.empty()) {
          if (f.nonblocking) return fail(EAGAIN);
          // The real clock does not emulate a DQBUF that blocks (the capture code never asks).
          if (real_clock_) return fail(EAGAIN);
          const int64_t t = d.next_ready(now_ns_);
          if (t == kNever) return fail(EAGAIN);  // a real DQBUF would block for ever
          now_ns_ = t;
          d.advance(now_ns_);
          if (d.done.empty()) return fail(EAGAIN);
        }
        const int index = d.done.front();
        d.done.erase(d.done.begin());
        buf->index = static_cast<uint32_t>(index);
        d.buffers[static_cast<size_t>(index)].state = Device::State::kDequeued;
      }
      if (buf->index >= d.buffers.size()) return fail(EINVAL);
      Device::Buffer& b = d.buffers[buf->index];
      if (request == VIDIOC_QBUF) {
        if (b.state != Device::State::kDequeued) return fail(EINVAL);
        b.state = Device::State::kQueued;
        d.queued.push_back(static_cast<int>(buf->index));
      }
      buf->length = static_cast<uint32_t>(b.length);
      buf->m.offset = static_cast<uint32_t>(buf->index * page_round(d.buffers[0].length));
      buf->bytesused = b.bytes_used;
      buf->sequence = b.sequence;
      buf->field = V4L2_FIELD_NONE;
      buf->timestamp.tv_sec = b.timestamp_ns / 1'000'000'000;
      buf->timestamp.tv_usec = (b.timestamp_ns % 1'000'000'000) / 1000;
      buf->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
      if (b.mapped > 0) buf->flags |= V4L2_BUF_FLAG_MAPPED;
      if (b.state == Device::State::kQueued) buf->flags |= V4L2_BUF_FLAG_QUEUED;
      if (b.state == Device::State::kDone) buf->flags |= V4L2_BUF_FLAG_DONE;
      if (b.error) buf->flags |= V4L2_BUF_FLAG_ERROR;
      return 0;
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      const int type = *static_cast<int*>(arg);
      if (type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (owned_by_other()) return fail(EBUSY);
      if (request == VIDIOC_STREAMOFF) {
        d.stream_off();
        return 0;
      }
      if (d.buffers.empty()) return fail(EINVAL);
      if (d.streaming) return 0;
      d.prepare_content();
      d.streaming = true;
      d.stream_start_ns = now_ns_;
      d.frame_index = 0;
      d.sequence = 0;
      return 0;
    }
    default:
      return fail(ENOTTY);
  }
}

}  // namespace ego3dpose::capture
