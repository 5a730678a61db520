#pragma once
// Live V4L2 frame sources: two cameras paired by timestamp, or one side-by-side stereo camera.
//
// Both run the same engine: non-blocking MMAP streaming on every device, poll() for readiness,
// drain each ready device with DQBUF until EAGAIN, convert each frame (MJPEG decode or YUYV →
// BGR) into a pool buffer and re-queue the driver buffer at once. A device that fails with
// ENODEV/EIO (or any other error) closes the set; it is reopened with exponential back-off while
// next() reports no_signal, and streaming resumes when it is back.

#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/capture/mjpeg.hpp>
#include <ego3dpose/capture/v4l2_device.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::capture {

// Thread contract: see FrameSource (one consumer thread).
class V4l2Source : public FrameSource {
 public:
  V4l2Source(const CaptureConfig& config, Syscalls& sys);
  ~V4l2Source() override;

  StartResult start() override;
  NextResult next(std::chrono::nanoseconds timeout) override;
  void stop() override;
  DropCounters counters() const override;
  std::string describe() const override;

  bool connected() const { return connected_; }

 private:
  struct Pending {
    PoolLease lease;
    int64_t timestamp_ns = 0;
    int64_t arrival_ns = 0;  // when we dequeued it
    uint32_t sequence = 0;
  };
  static constexpr int kPendingPerEye = 3;
  struct Eye {
    std::unique_ptr<V4l2Device> device;
    std::array<Pending, kPendingPerEye> pending;
    int pending_count = 0;
    bool have_last = false;
    bool have_sequence = false;
    int64_t last_timestamp_ns = 0;
    uint32_t last_sequence = 0;
    int bad_timestamps_in_row = 0;
    // Added to the driver's timestamps: moves a timeline that jumped onto the old one, so the
    // eyes of a pair stay comparable (an offset between them would stop all pairing).
    int64_t clock_correction_ns = 0;
    // The device's own frame interval (measured: auto-exposure can lower the rate) and the
    // sequence number of the last accepted frame: together they predict its next timestamp.
    int64_t frame_interval_ns = 0;
    uint32_t last_accepted_sequence = 0;
    bool sequence_advances = false;  // some drivers leave the sequence at 0
  };
  enum class Counter {
    kDelivered,
    kUnpaired,
    kCorrupt,
    kWrongSize,
    kBadTimestamp,
    kDriver,
    kPoolExhausted,
    kStale,
    kReconnects,
    kCount
  };
  enum class LogKind { kDevice, kReconnect, kCorrupt, kWrongSize, kTimestamp, kPool, kCount };

  bool pair_mode() const { return config_.source == SourceKind::kV4l2Pair; }
  IoStatus open_all();
  void close_all();
  void lose_devices(const IoStatus& why);
  void drain(int eye_index, int64_t now_ns);
  void handle_buffer(int eye_index, DriverBufferLease& buffer, int64_t now_ns);
  bool convert(const DriverBufferLease& buffer, cv::Mat& out, int64_t now_ns);
  // The frame's timestamp on this eye's continuous timeline, or nullopt to drop the frame.
  // `driver_clock`: the timestamp is the driver's (a clock that can jump), not our arrival time.
  std::optional<int64_t> accept_timestamp(Eye& eye, int64_t raw_timestamp_ns, uint32_t sequence,
                                          bool driver_clock, int64_t now_ns);
  int64_t clock_jump_ns() const;
  void try_pair();
  void offer(StereoFrame&& frame);
  void drop_pending_front(Eye& eye);
  void note_unpaired_head();
  void count(Counter c, uint64_t n = 1) {
    counters_[static_cast<size_t>(c)].fetch_add(n, std::memory_order_relaxed);
  }
  // True when a message of this kind may be logged now; `suffix` notes how many were held back.
  bool may_log(LogKind kind, int64_t now_ns, std::string& suffix);
  NextResult deliver(int64_t now_ns);
  int64_t pair_tolerance_ns() const;

  CaptureConfig config_;
  Syscalls& sys_;
  uint32_t fourcc_ = 0;
  std::unique_ptr<FramePool> pool_;
  std::vector<Eye> eyes_;
  MjpegDecoder decoder_;
  cv::Mat yuyv_header_;  // re-pointed at each YUYV driver buffer (no allocation)
  std::string error_text_;

  bool started_ = false;
  bool connected_ = false;
  int64_t retry_at_ns_ = 0;
  int64_t backoff_ns_ = 0;
  // Pair mode: added to each eye's timestamps before pairing. Estimated from the arrival times
  // when no pair has formed for timestamp_resync_frames heads, so a constant offset between the
  // eyes' clocks (from the first frame, where no per-eye jump shows) is paired out. The eye
  // whose timestamps sit closer to its arrival times keeps its clock; the other is moved.
  std::array<int64_t, 2> pair_shift_ns_{};
  int heads_unpaired_in_row_ = 0;
  int64_t last_delivery_ns_ = 0;
  std::string lost_reason_;
  StereoFrame ready_;
  bool have_ready_ = false;
  uint64_t next_sequence_ = 0;
  std::array<std::atomic<uint64_t>, static_cast<size_t>(Counter::kCount)> counters_{};
  std::array<log::Limiter, static_cast<size_t>(LogKind::kCount)> limiters_{};
  std::shared_ptr<spdlog::logger> logger_;
};

}  // namespace ego3dpose::capture
