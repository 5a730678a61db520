#pragma once
// Frame buffers from a fixed pool, and the stereo pair that a FrameSource hands out.
//
// Ownership (STYLE 2/3): the pool owns every buffer for its whole life; a consumer borrows one
// through a PoolLease, a move-only handle whose destructor gives the buffer back. There is no
// "release" call to forget. A StereoFrame owns the leases of its images, so dropping the frame
// returns its buffers. The pool must outlive every lease it handed out (checked: destroying a
// pool with buffers still out is a bug and aborts).

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace ego3dpose::capture {

class FramePool;

// One image buffer, allocated once when its pool is made. Non-copyable and non-movable: its
// address is its identity while leases point at it.
class FrameBuffer {
 public:
  FrameBuffer(int width, int height, int type);
  FrameBuffer(const FrameBuffer&) = delete;
  FrameBuffer& operator=(const FrameBuffer&) = delete;

  // The whole buffer; writing into it never reallocates as long as size and type are kept.
  cv::Mat& image() { return image_; }
  const cv::Mat& image() const { return image_; }

 private:
  cv::Mat image_;
};

// A borrowed pool buffer. Move-only; the destructor (or reset) returns the buffer.
// Thread contract: a lease may be moved to and destroyed on any thread (the pool's return path
// is thread-safe); one lease is used by one thread at a time.
class PoolLease {
 public:
  PoolLease() = default;
  PoolLease(PoolLease&& other) noexcept;
  PoolLease& operator=(PoolLease&& other) noexcept;
  PoolLease(const PoolLease&) = delete;
  PoolLease& operator=(const PoolLease&) = delete;
  ~PoolLease() { reset(); }

  explicit operator bool() const { return pool_ != nullptr; }
  FrameBuffer& buffer() const;
  cv::Mat& image() const { return buffer().image(); }
  int index() const { return index_; }
  // Returns the buffer now (no-op on an empty lease).
  void reset();

 private:
  friend class FramePool;
  PoolLease(FramePool* pool, int index) : pool_(pool), index_(index) {}
  FramePool* pool_ = nullptr;
  int index_ = -1;
};

// A fixed set of equally sized buffers.
// Thread contract: thread-safe (acquire on the producer thread, leases returned from any thread).
// Neither acquire nor return allocates.
class FramePool {
 public:
  FramePool(int count, int width, int height, int type);
  FramePool(const FramePool&) = delete;
  FramePool& operator=(const FramePool&) = delete;
  ~FramePool();

  // A free buffer, or an empty lease when all are out (the caller drops its frame and counts it).
  PoolLease acquire();
  int size() const { return static_cast<int>(buffers_.size()); }
  int available() const;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  friend class PoolLease;
  void give_back(int index);

  int width_;
  int height_;
  std::vector<std::unique_ptr<FrameBuffer>> buffers_;
  mutable std::mutex mutex_;
  std::vector<int> free_;  // capacity reserved for every buffer: push_back never allocates
};

// Both eyes of one instant (STYLE 4): one capture timestamp, one stereo sequence number and the
// per-eye sequence numbers the driver gave.
// `left` and `right` are views into pool buffers (possibly two halves of one buffer); they are
// valid while this frame lives. Copying the cv::Mat headers out keeps the memory mapped but not
// reserved: the pool will overwrite it once the frame is gone.
// Thread contract: a value; move it to the thread that uses it.
struct StereoFrame {
  cv::Mat left;  // 8-bit BGR (CV_8UC3)
  cv::Mat right;
  int64_t timestamp_ns = 0;                   // CLOCK_MONOTONIC capture time of the pair
  std::array<int64_t, 2> eye_timestamp_ns{};  // each eye's own capture time (equal for one device)
  uint64_t sequence = 0;                      // counts pairs this source delivered, from 0
  std::array<uint32_t, 2> eye_sequence{};     // the driver's per-device frame counters
  // A replayed pair's capture time in its recording (what its IMU samples are timed against);
  // 0 for live capture and for replays without recorded times.
  int64_t recorded_ns = 0;
  std::array<PoolLease, 2> leases;  // what keeps the images' buffers; [1] empty for SBS

  bool empty() const { return left.empty() || right.empty(); }
};

}  // namespace ego3dpose::capture
