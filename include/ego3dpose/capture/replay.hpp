#pragma once
// Replay of recorded stereo frames, and the pacing every replay source shares.
//
// Pacer and Clock are kept apart from the folder reader so that other recorded-sequence readers
// (the EuRoC-layout reader in src/data) can reuse pacing and looping with their own timestamps.

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <ego3dpose/capture/frame_source.hpp>

namespace ego3dpose::capture {

// Where replay time comes from. Thread contract: implementations are thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t now_ns() = 0;  // CLOCK_MONOTONIC or a virtual equivalent
  virtual void sleep_until_ns(int64_t t_ns) = 0;
};

// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME).
Clock& monotonic_clock();

// A virtual clock that only moves when told or when slept on: stepped, deterministic replay
// (tests, offline evaluation) runs the same pacing code without waiting.
class ManualClock : public Clock {
 public:
  explicit ManualClock(int64_t start_ns = 0) : now_ns_(start_ns) {}
  int64_t now_ns() override { return now_ns_; }
  void sleep_until_ns(int64_t t_ns) override {
    if (t_ns > now_ns_) now_ns_ = t_ns;
  }
  void advance(int64_t ns) { now_ns_ += ns; }

 private:
  int64_t now_ns_;
};

// Decides when each frame of a recording is released.
//   rate_hz > 0: frame i at anchor + i / rate_hz;
//   rate_hz == 0 with recorded timestamps: at anchor + (t_i − t_0) / speed;
//   as_fast_as_possible: at once.
// The anchor is the clock's time at the first frame after construction or reset() (a loop).
// A consumer that falls more than `max_lag_ns` behind re-anchors rather than receiving a burst.
// Thread contract: thread-bound.
class Pacer {
 public:
  enum class Mode { kAsFastAsPossible, kFixedRate, kRecorded };
  struct Options {
    Mode mode = Mode::kFixedRate;
    double rate_hz = 30.0;  // kFixedRate
    double speed = 1.0;     // kRecorded: 2 = twice as fast
    int64_t max_lag_ns = 500'000'000;
  };
  Pacer(Clock& clock, Options options);

  // The release time of the next frame, whose recorded timestamp is `recorded_ns` (ignored
  // unless kRecorded). Call once per frame, in order.
  int64_t schedule(int64_t recorded_ns = 0);
  // Sleeps until `due_ns` if that is not after `deadline_ns` (true), else until the deadline.
  bool wait(int64_t due_ns, int64_t deadline_ns);
  // The next frame starts a new timeline (after a loop or a pause).
  void reset() { anchored_ = false; }
  Clock& clock() { return clock_; }

 private:
  Clock& clock_;
  Options options_;
  bool anchored_ = false;
  int64_t anchor_clock_ns_ = 0;
  int64_t anchor_recorded_ns_ = 0;
  int64_t last_recorded_ns_ = 0;
  uint64_t index_ = 0;
};

// One stereo pair of files.
struct StereoFilePair {
  std::string left;
  std::string right;
};

// Finds the pairs of a plain folder: `left/` and `right/` subfolders with the same file names,
// or `<name>_left.<ext>` / `<name>_right.<ext>` side by side. Sorted by name, numbers compared as
// numbers. Files without a partner are listed in `unpaired`. Throws std::runtime_error naming
// the folder when it does not exist.
std::vector<StereoFilePair> find_stereo_pairs(const std::string& folder,
                                              std::vector<std::string>* unpaired = nullptr);

// A FrameSource over a folder of stereo image pairs.
// Timestamps are the release times on `clock` (CLOCK_MONOTONIC for the real clock), as a camera
// would stamp them. An unreadable image is dropped (corrupt) and one of another size than the
// first pair is dropped (wrong_size); replay goes on with the next pair.
// Thread contract: see FrameSource.
class FolderReplaySource : public FrameSource {
 public:
  struct Options {
    std::string folder;
    double rate_hz = 30.0;  // 0: as fast as possible
    bool loop = false;
    int frames_in_flight = 2;
    // When not empty: replay these pairs instead of scanning `folder` (a sequence reader such as
    // the EuRoC one found them).
    std::vector<StereoFilePair> pairs;
    // Optional, one per pair: the recorded capture times (each frame's StereoFrame::recorded_ns).
    // With speed > 0 they pace the replay (rate_hz is then ignored): speed 1 = as recorded.
    std::vector<int64_t> recorded_ns;
    double speed = 0.0;
    std::string kind = "replay_folder";  // names the source in describe()
  };
  FolderReplaySource(Options options, Clock& clock);
  ~FolderReplaySource() override;

  StartResult start() override;
  NextResult next(std::chrono::nanoseconds timeout) override;
  void stop() override;
  DropCounters counters() const override;
  std::string describe() const override;

  size_t pair_count() const { return pairs_.size(); }

 private:
  bool load_into(const std::string& path, cv::Mat& out, cv::Mat& scratch);

  Options options_;
  Pacer pacer_;
  std::vector<StereoFilePair> pairs_;
  std::unique_ptr<FramePool> pool_;
  cv::Mat scratch_;
  size_t index_ = 0;
  bool scheduled_ = false;
  int64_t due_ns_ = 0;
  bool started_ = false;
  uint64_t sequence_ = 0;
  std::array<std::atomic<uint64_t>, 3> counts_{};  // delivered, corrupt, wrong_size
};

}  // namespace ego3dpose::capture
