#pragma once
// The one interface every frame source implements (STYLE 7): V4L2 pair, V4L2 side-by-side,
// folder replay. Nothing downstream knows which one runs.
//
// Error model (STYLE 8): start-up problems (bad config, a device without the wanted format) are
// returned by start(); run-time conditions (no frame yet, camera gone, end of a recording) are
// the status of next(). Neither throws.

#include <chrono>
#include <cstdint>
#include <string>

#include <ego3dpose/capture/frame.hpp>

namespace ego3dpose::capture {

enum class FrameStatus {
  kOk,           // `frame` holds a pair
  kTimeout,      // nothing within the timeout, the source is healthy
  kNoSignal,     // a camera is gone (being retried) or has sent nothing for a while
  kEndOfStream,  // a recording ended (never for live cameras)
  kError         // the source cannot go on; `message` says why
};

const char* to_string(FrameStatus status);

struct NextResult {
  FrameStatus status = FrameStatus::kTimeout;
  StereoFrame frame;    // only for kOk
  std::string message;  // for kNoSignal and kError; empty (no allocation) otherwise
};

// Frames a source did not deliver, by reason, and other counts worth reporting.
struct DropCounters {
  uint64_t delivered = 0;       // pairs returned by next()
  uint64_t unpaired = 0;        // one eye's frame with no partner within the tolerance
  uint64_t corrupt = 0;         // undecodable / truncated MJPEG, unreadable image file
  uint64_t wrong_size = 0;      // a frame whose size differs from the negotiated one
  uint64_t bad_timestamp = 0;   // a timestamp that went back or stalled
  uint64_t driver = 0;          // gaps in the driver's sequence numbers (lost in the driver)
  uint64_t pool_exhausted = 0;  // no free pool buffer (the consumer holds too many frames)
  uint64_t stale = 0;           // a complete pair replaced by a newer one before delivery
  uint64_t reconnects = 0;      // times a vanished camera came back

  uint64_t dropped() const {
    return unpaired + corrupt + wrong_size + bad_timestamp + driver + pool_exhausted + stale;
  }
};

struct StartResult {
  bool ok = true;
  std::string message;
};

// Thread contract: thread-bound. One consumer thread calls start, next, stop; counters() may be
// called from any thread (it reads atomics). Frames may be moved to and dropped on other threads.
class FrameSource {
 public:
  virtual ~FrameSource() = default;

  virtual StartResult start() = 0;
  // Waits up to `timeout` for the next pair.
  virtual NextResult next(std::chrono::nanoseconds timeout) = 0;
  virtual void stop() = 0;
  virtual DropCounters counters() const = 0;
  // One line for logs: kind, devices or folder, format.
  virtual std::string describe() const = 0;
};

}  // namespace ego3dpose::capture
