#include <algorithm>
#include <cerrno>
#include <cstdlib>

#include <fmt/format.h>
#include <linux/videodev2.h>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/capture/syscalls.hpp>
#include <ego3dpose/capture/v4l2_source.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::capture {
namespace {

// poll() takes milliseconds; round up so a wait always makes progress.
int wait_ms(int64_t ns) {
  if (ns <= 0) return 0;
  return static_cast<int>(std::min<int64_t>((ns + 999'999) / 1'000'000, 60'000));
}

}  // namespace

V4l2Source::V4l2Source(const CaptureConfig& config, Syscalls& sys)
    : config_(config),
      sys_(sys),
      fourcc_(fourcc_from_name(config.pixel_format)),
      logger_(log::get("capture")) {
  const int eyes = pair_mode() ? 2 : 1;
  for (int i = 0; i < eyes; ++i) {
    Eye eye;
    eye.device = std::make_unique<V4l2Device>(sys_);
    eyes_.push_back(std::move(eye));
  }
  // Buffers held at once: pair mode keeps up to kPendingPerEye frames per eye waiting for a
  // partner, one being converted, the ready pair, and the consumer's frames in flight.
  const int count = pair_mode() ? 2 * kPendingPerEye + 1 + 2 + 2 * config_.frames_in_flight
                                : 1 + 1 + config_.frames_in_flight;
  pool_ = std::make_unique<FramePool>(count, config_.width, config_.height, CV_8UC3);
}

V4l2Source::~V4l2Source() {
  stop();
}

std::string V4l2Source::describe() const {
  std::string devices;
  for (const std::string& d : config_.devices)
    devices += (devices.empty() ? "" : " + ") + d;
  return fmt::format("{} {} {} {}x{} @ {} fps", to_string(config_.source), devices,
                     fourcc_to_string(fourcc_), config_.width, config_.height, config_.fps);
}

DropCounters V4l2Source::counters() const {
  auto get = [&](Counter c) {
    return counters_[static_cast<size_t>(c)].load(std::memory_order_relaxed);
  };
  DropCounters d;
  d.delivered = get(Counter::kDelivered);
  d.unpaired = get(Counter::kUnpaired);
  d.corrupt = get(Counter::kCorrupt);
  d.wrong_size = get(Counter::kWrongSize);
  d.bad_timestamp = get(Counter::kBadTimestamp);
  d.driver = get(Counter::kDriver);
  d.pool_exhausted = get(Counter::kPoolExhausted);
  d.stale = get(Counter::kStale);
  d.reconnects = get(Counter::kReconnects);
  return d;
}

bool V4l2Source::may_log(LogKind kind, int64_t now_ns, std::string& suffix) {
  return limiters_[static_cast<size_t>(kind)].allow(now_ns, suffix);
}

int64_t V4l2Source::pair_tolerance_ns() const {
  int64_t period = eyes_[0].device->format().frame_period_ns;
  if (period <= 0) period = config_.frame_period_ns();
  return static_cast<int64_t>(config_.pair_tolerance * static_cast<double>(period));
}

IoStatus V4l2Source::open_all() {
  pair_shift_ns_ = {0, 0};  // reopened devices: their clocks are estimated afresh
  heads_unpaired_in_row_ = 0;
  for (size_t i = 0; i < eyes_.size(); ++i) {
    Eye& eye = eyes_[i];
    V4l2Device& device = *eye.device;
    IoStatus s = device.open(config_.devices[i]);
    if (s.ok()) s = device.negotiate(fourcc_, config_.width, config_.height, config_.fps);
    if (s.ok()) s = device.start_streaming(config_.buffer_count);
    if (!s.ok()) return s;
    eye.have_last = false;
    eye.have_sequence = false;
    eye.bad_timestamps_in_row = 0;
    eye.clock_correction_ns = 0;  // a reopened device starts on the system's monotonic clock
    eye.sequence_advances = false;
    const int64_t period = device.format().frame_period_ns;
    if (period > 0 && std::llabs(period - config_.frame_period_ns()) > period / 20) {
      logger_->warn("'{}' runs at {:.2f} fps, not the configured {} fps", device.path(),
                    1e9 / static_cast<double>(period), config_.fps);
    }
  }
  return {};
}

void V4l2Source::close_all() {
  for (Eye& eye : eyes_) {
    for (Pending& p : eye.pending)
      p.lease.reset();
    eye.pending_count = 0;
    eye.device->close();
  }
}

void V4l2Source::lose_devices(const IoStatus& why) {
  const int64_t now = sys_.monotonic_ns();
  std::string suffix;
  if (may_log(LogKind::kDevice, now, suffix)) {
    logger_->error("{}; camera lost, retrying every {}..{} ms{}", why.message,
                   config_.retry_initial_ms, config_.retry_max_ms, suffix);
  }
  close_all();
  connected_ = false;
  lost_reason_ = why.message;
  backoff_ns_ = static_cast<int64_t>(config_.retry_initial_ms) * 1'000'000;
  retry_at_ns_ = now + backoff_ns_;
}

StartResult V4l2Source::start() {
  if (fourcc_ == 0)
    return {false, "capture.pixel_format '" + config_.pixel_format + "' is not mjpeg or yuyv"};
  const size_t wanted = pair_mode() ? 2 : 1;
  if (config_.devices.size() != wanted) {
    return {false, fmt::format("capture.devices: {} needs {} device(s), got {}",
                               to_string(config_.source), wanted, config_.devices.size())};
  }
  started_ = true;
  last_delivery_ns_ = sys_.monotonic_ns();
  const IoStatus s = open_all();
  if (s.ok()) {
    connected_ = true;
    logger_->info("capturing from {}", describe());
    return {};
  }
  if (s.device_lost()) {
    // A camera not plugged in yet is a run-time condition: serve "no signal" until it appears.
    lose_devices(s);
    return {};
  }
  close_all();
  started_ = false;
  return {false, s.message};
}

void V4l2Source::stop() {
  close_all();
  ready_ = StereoFrame{};
  have_ready_ = false;
  started_ = false;
  connected_ = false;
}

NextResult V4l2Source::deliver(int64_t now_ns) {
  NextResult result;
  result.status = FrameStatus::kOk;
  result.frame = std::move(ready_);
  result.frame.sequence = next_sequence_++;
  have_ready_ = false;
  last_delivery_ns_ = now_ns;
  count(Counter::kDelivered);
  return result;
}

NextResult V4l2Source::next(std::chrono::nanoseconds timeout) {
  if (!started_) return {FrameStatus::kError, {}, "capture source not started"};
  const int64_t deadline = sys_.monotonic_ns() + timeout.count();
  for (;;) {
    int64_t now = sys_.monotonic_ns();
    if (!connected_) {
      if (now >= retry_at_ns_) {
        const IoStatus s = open_all();
        if (s.ok()) {
          connected_ = true;
          count(Counter::kReconnects);
          last_delivery_ns_ = now;
          logger_->info("camera back, capturing again from {}", describe());
          continue;
        }
        close_all();
        std::string suffix;
        if (may_log(LogKind::kReconnect, now, suffix)) {
          logger_->warn("{} (retrying in {} ms){}", s.message, backoff_ns_ / 1'000'000, suffix);
        }
        lost_reason_ = s.message;
        backoff_ns_ =
            std::min(2 * backoff_ns_, static_cast<int64_t>(config_.retry_max_ms) * 1'000'000);
        retry_at_ns_ = now + backoff_ns_;
      }
      if (now >= deadline) return {FrameStatus::kNoSignal, {}, lost_reason_};
      sys_.poll(nullptr, 0, wait_ms(std::min(retry_at_ns_, deadline) - now));
      continue;
    }
    // Poll even when the time is up (timeout 0), so next(0) takes a frame that is ready.
    std::array<pollfd, 2> fds{};
    for (size_t i = 0; i < eyes_.size(); ++i) {
      fds[i].fd = eyes_[i].device->fd();
      fds[i].events = POLLIN;
    }
    const int r = sys_.poll(fds.data(), static_cast<nfds_t>(eyes_.size()), wait_ms(deadline - now));
    if (r < 0 && errno != EINTR) {
      lose_devices(eyes_[0].device->fail("poll", errno));
      continue;
    }
    now = sys_.monotonic_ns();
    for (size_t i = 0; r > 0 && i < eyes_.size() && connected_; ++i) {
      const short revents = fds[i].revents;
      if (revents & (POLLIN | POLLERR | POLLHUP | POLLNVAL)) drain(static_cast<int>(i), now);
      if (connected_ && (revents & (POLLERR | POLLHUP | POLLNVAL))) {
        // DQBUF did not say what is wrong; poll did.
        lose_devices({EIO, fmt::format("'{}' poll: {}", eyes_[i].device->path(),
                                       (revents & POLLHUP) ? "hang-up" : "error")});
      }
    }
    if (!connected_) continue;
    if (have_ready_) return deliver(now);
    if (now >= deadline) {
      const int64_t quiet_ns = now - last_delivery_ns_;
      if (quiet_ns >= static_cast<int64_t>(config_.no_signal_after_ms) * 1'000'000) {
        return {FrameStatus::kNoSignal,
                {},
                fmt::format("no frame pair from {} for {} ms", describe(), quiet_ns / 1'000'000)};
      }
      return {};
    }
  }
}

void V4l2Source::drain(int eye_index, int64_t now_ns) {
  V4l2Device& device = *eyes_[static_cast<size_t>(eye_index)].device;
  // Everything the driver has done now, oldest first; bounded so a misbehaving driver cannot
  // keep us here.
  for (int n = 0; n < 2 * device.buffer_count() + 2; ++n) {
    DriverBufferLease buffer;
    IoStatus s = device.dequeue(buffer);
    if (s.err == EAGAIN) return;
    if (!s.ok()) {
      lose_devices(s);
      return;
    }
    handle_buffer(eye_index, buffer, now_ns);
    buffer.reset();  // re-queue at once: the driver needs it for the next frame
    s = device.take_requeue_error();
    if (!s.ok()) {
      lose_devices(s);
      return;
    }
  }
}

int64_t V4l2Source::clock_jump_ns() const {
  // Far above a driver's timestamp jitter and the drift of a frame rate that auto-exposure
  // lowers between two frames, so only a real jump of the device's clock exceeds it.
  constexpr int64_t kMinJumpNs = 100'000'000;
  int64_t period = eyes_[0].device->format().frame_period_ns;
  if (period <= 0) period = config_.frame_period_ns();
  return std::max(kMinJumpNs, 3 * period);
}

std::optional<int64_t> V4l2Source::accept_timestamp(Eye& eye, int64_t raw_timestamp_ns,
                                                    uint32_t sequence, bool driver_clock,
                                                    int64_t now_ns) {
  int64_t timestamp = raw_timestamp_ns + eye.clock_correction_ns;
  if (!eye.have_last) {
    eye.frame_interval_ns = eyes_[0].device->format().frame_period_ns;
    if (eye.frame_interval_ns <= 0) eye.frame_interval_ns = config_.frame_period_ns();
  } else {
    // Frames since the last accepted one, by the driver's counter (1 when it is not kept).
    uint32_t frames = sequence - eye.last_accepted_sequence;  // wraps like the counter
    if (frames != 0) eye.sequence_advances = true;
    if (frames == 0 || frames > 10'000) frames = 1;
    // Where the device's own timeline puts this frame. Only a frame well before that is a clock
    // jump: one after it is a gap (the camera sent nothing for a while, which moves the
    // sequence by one), and when we got the frame does not count at all, since a capture
    // thread that runs late (a loaded machine) is not a jump either.
    const int64_t predicted =
        eye.last_timestamp_ns + static_cast<int64_t>(frames) * eye.frame_interval_ns;
    const int64_t jump = timestamp - predicted;
    const bool went_back = timestamp <= eye.last_timestamp_ns;
    const bool jumped_back = driver_clock && eye.sequence_advances && jump < -clock_jump_ns();
    if (went_back || jumped_back) {
      // A stalled or jumped clock stays off, so only a run of such frames moves the timeline.
      if (++eye.bad_timestamps_in_row < config_.timestamp_resync_frames) {
        std::string suffix;
        if (may_log(LogKind::kTimestamp, now_ns, suffix)) {
          logger_->warn(
              "'{}': timestamp {} ms before where the frame count puts it; frame "
              "dropped{}",
              eye.device->path(), -jump / 1'000'000, suffix);
        }
        return std::nullopt;
      }
      // Re-anchor: the new timeline continues the old one where the frame count puts it.
      eye.clock_correction_ns -= jump;
      timestamp = predicted;
      logger_->warn(
          "'{}': timestamps off for {} frames in a row; moved the new timeline by {:+} ms "
          "onto the old one",
          eye.device->path(), eye.bad_timestamps_in_row, -jump / 1'000'000);
      if (timestamp <= eye.last_timestamp_ns) timestamp = eye.last_timestamp_ns + 1;
    } else if (driver_clock) {
      // Follow the device's real rate (auto-exposure lowers it in the dark), ignoring gaps.
      const int64_t interval = (timestamp - eye.last_timestamp_ns) / static_cast<int64_t>(frames);
      if (std::llabs(interval - eye.frame_interval_ns) < eye.frame_interval_ns / 4) {
        eye.frame_interval_ns += (interval - eye.frame_interval_ns) / 16;
      }
    }
  }
  eye.bad_timestamps_in_row = 0;
  eye.have_last = true;
  eye.last_timestamp_ns = timestamp;
  eye.last_accepted_sequence = sequence;
  return timestamp;
}

bool V4l2Source::convert(const DriverBufferLease& buffer, cv::Mat& out, int64_t now_ns) {
  const NegotiatedFormat& f = eyes_[0].device->format();
  std::string suffix;
  if (fourcc_ == V4L2_PIX_FMT_YUYV) {
    const uint32_t expected = f.bytes_per_line * static_cast<uint32_t>(f.height);
    if (buffer.bytes_used() != expected) {
      count(Counter::kWrongSize);
      if (may_log(LogKind::kWrongSize, now_ns, suffix)) {
        logger_->warn("YUYV frame of {} bytes, expected {} ({}x{}); dropped{}", buffer.bytes_used(),
                      expected, f.width, f.height, suffix);
      }
      return false;
    }
    yuyv_header_ =
        cv::Mat(f.height, f.width, CV_8UC2, const_cast<uint8_t*>(buffer.data()), f.bytes_per_line);
    cv::cvtColor(yuyv_header_, out, cv::COLOR_YUV2BGR_YUYV);
    return true;
  }
  switch (decoder_.decode(buffer.data(), buffer.bytes_used(), out, &error_text_)) {
    case MjpegStatus::kOk:
      return true;
    case MjpegStatus::kWrongSize:
      count(Counter::kWrongSize);
      if (may_log(LogKind::kWrongSize, now_ns, suffix)) {
        logger_->warn("MJPEG {}, expected {}x{}; dropped{}", error_text_, f.width, f.height,
                      suffix);
      }
      return false;
    case MjpegStatus::kCorrupt:
      count(Counter::kCorrupt);
      if (may_log(LogKind::kCorrupt, now_ns, suffix)) {
        logger_->warn("corrupt MJPEG frame ({} bytes): {}; dropped{}", buffer.bytes_used(),
                      error_text_, suffix);
      }
      return false;
  }
  return false;
}

void V4l2Source::handle_buffer(int eye_index, DriverBufferLease& buffer, int64_t now_ns) {
  Eye& eye = eyes_[static_cast<size_t>(eye_index)];
  if (eye.have_sequence && buffer.sequence() > eye.last_sequence + 1) {
    count(Counter::kDriver, buffer.sequence() - eye.last_sequence - 1);
  }
  eye.have_sequence = true;
  eye.last_sequence = buffer.sequence();
  if (buffer.flags() & V4L2_BUF_FLAG_ERROR) {
    // The driver says the data is damaged (e.g. a USB payload error).
    count(Counter::kCorrupt);
    return;
  }
  // Only a MONOTONIC driver clock can be compared across devices; otherwise use arrival time.
  const bool monotonic =
      (buffer.flags() & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  const std::optional<int64_t> accepted = accept_timestamp(
      eye, monotonic ? buffer.timestamp_ns() : now_ns, buffer.sequence(), monotonic, now_ns);
  if (!accepted) {
    count(Counter::kBadTimestamp);
    return;
  }
  const int64_t timestamp = *accepted;
  PoolLease lease = pool_->acquire();
  if (!lease) {
    count(Counter::kPoolExhausted);
    std::string suffix;
    if (may_log(LogKind::kPool, now_ns, suffix)) {
      logger_->warn("all {} frame buffers are held by consumers; frame dropped{}", pool_->size(),
                    suffix);
    }
    return;
  }
  if (!convert(buffer, lease.image(), now_ns)) return;

  if (!pair_mode()) {
    StereoFrame frame;
    frame.leases[0] = std::move(lease);
    const cv::Mat& full = frame.leases[0].image();
    const int half = full.cols / 2;
    frame.left = full.colRange(0, half);
    frame.right = full.colRange(half, 2 * half);
    if (config_.swap_lr) std::swap(frame.left, frame.right);
    frame.timestamp_ns = timestamp;
    frame.eye_timestamp_ns = {timestamp, timestamp};
    frame.eye_sequence = {buffer.sequence(), buffer.sequence()};
    offer(std::move(frame));
    return;
  }
  if (eye.pending_count == kPendingPerEye) drop_pending_front(eye);
  Pending& p = eye.pending[static_cast<size_t>(eye.pending_count++)];
  p.lease = std::move(lease);
  p.timestamp_ns = timestamp;
  p.arrival_ns = now_ns;
  p.sequence = buffer.sequence();
  try_pair();
}

void V4l2Source::drop_pending_front(Eye& eye) {
  eye.pending[0].lease.reset();
  for (int j = 1; j < eye.pending_count; ++j) {
    eye.pending[static_cast<size_t>(j - 1)] = std::move(eye.pending[static_cast<size_t>(j)]);
  }
  --eye.pending_count;
  count(Counter::kUnpaired);
}

void V4l2Source::note_unpaired_head() {
  Eye& a = eyes_[0];
  Eye& b = eyes_[1];
  // Called with both heads present, before one is dropped.
  if (++heads_unpaired_in_row_ < config_.timestamp_resync_frames) return;
  heads_unpaired_in_row_ = 0;
  // Both eyes deliver but never pair: their clocks disagree. Frames of both eyes are dequeued
  // by this one thread, so their arrival times are comparable even when it runs late.
  const Pending& pa = a.pending[static_cast<size_t>(a.pending_count - 1)];
  const Pending& pb = b.pending[static_cast<size_t>(b.pending_count - 1)];
  const int64_t lag_a = pa.arrival_ns - (pa.timestamp_ns + pair_shift_ns_[0]);
  const int64_t lag_b = pb.arrival_ns - (pb.timestamp_ns + pair_shift_ns_[1]);
  const int64_t offset = lag_b - lag_a;  // add to b's time to put it on a's timeline
  if (std::llabs(offset) <= pair_tolerance_ns()) return;
  logger_->warn(
      "'{}' and '{}' have not paired for {} frames: their clocks differ by {:+} ms; "
      "pairing with that offset",
      a.device->path(), b.device->path(), config_.timestamp_resync_frames, offset / 1'000'000);
  // A correct clock stamps its frames a little before they arrive; keep the eye nearer to that.
  if (std::llabs(lag_a) <= std::llabs(lag_b)) {
    pair_shift_ns_[1] += offset;
  } else {
    pair_shift_ns_[0] -= offset;
  }
}

void V4l2Source::try_pair() {
  Eye& a = eyes_[0];
  Eye& b = eyes_[1];
  const int64_t tolerance = pair_tolerance_ns();
  // Both eyes' frames on the common timeline.
  const auto a_time = [&](int j) {
    return a.pending[static_cast<size_t>(j)].timestamp_ns + pair_shift_ns_[0];
  };
  const auto b_time = [&](int j) {
    return b.pending[static_cast<size_t>(j)].timestamp_ns + pair_shift_ns_[1];
  };
  // Frames come in timestamp order per eye, so a head older than the other head by more than
  // the tolerance can never be paired.
  while (a.pending_count > 0 && b.pending_count > 0) {
    const int64_t dt = a_time(0) - b_time(0);
    if (dt < -tolerance) {
      note_unpaired_head();
      drop_pending_front(a);
      continue;
    }
    if (dt > tolerance) {
      note_unpaired_head();
      drop_pending_front(b);
      continue;
    }
    // Nearest wins: a later frame of one eye that is even closer to the other's head.
    if (a.pending_count > 1 && std::llabs(a_time(1) - b_time(0)) < std::llabs(dt)) {
      drop_pending_front(a);
      continue;
    }
    if (b.pending_count > 1 && std::llabs(b_time(1) - a_time(0)) < std::llabs(dt)) {
      drop_pending_front(b);
      continue;
    }
    heads_unpaired_in_row_ = 0;
    StereoFrame frame;
    frame.leases[0] = std::move(a.pending[0].lease);
    frame.leases[1] = std::move(b.pending[0].lease);
    frame.left = frame.leases[0].image();
    frame.right = frame.leases[1].image();
    frame.eye_timestamp_ns = {a_time(0), b_time(0)};
    // The pair's instant: midway between the eyes' exposures.
    frame.timestamp_ns = b_time(0) + dt / 2;
    frame.eye_sequence = {a.pending[0].sequence, b.pending[0].sequence};
    for (Eye* e : {&a, &b}) {
      for (int j = 1; j < e->pending_count; ++j) {
        e->pending[static_cast<size_t>(j - 1)] = std::move(e->pending[static_cast<size_t>(j)]);
      }
      --e->pending_count;
    }
    offer(std::move(frame));
  }
}

void V4l2Source::offer(StereoFrame&& frame) {
  // Newest wins: a pair not yet taken is replaced by a newer one (STYLE 5).
  if (have_ready_) count(Counter::kStale);
  ready_ = std::move(frame);
  have_ready_ = true;
}

}  // namespace ego3dpose::capture
