#pragma once
// The serving pipeline (DESIGN "Data flow"): FrameSource → newest-wins slot → preprocessing and
// inference → publishers. The same stages run threaded (the daemon: a capture thread and an
// inference thread) or stepped in the caller's thread (replay tests, evaluation), and give the
// same poses for the same frames.
//
// Thread contract: start/stop/step from one controlling thread; status() from any thread.
// Sinks are called from the inference thread and must only enqueue.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/core/clock.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/pose_frame.hpp>
#include <ego3dpose/pipeline/gravity_source.hpp>
#include <ego3dpose/pipeline/newest_wins_slot.hpp>
#include <ego3dpose/pipeline/pose_pool.hpp>
#include <ego3dpose/pipeline/stage_stats.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace YAML {
class Node;
}

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::capture {
class MjpegEncoder;
}
namespace ego3dpose::pipeline {

class SystemdNotifier;

// The network behind an interface, so the pipeline (and its sanitizer tests) need no libtorch;
// the daemon adapts model::PoseEstimator to it.
class PoseModel {
 public:
  virtual ~PoseModel() = default;
  // `input` is 2×3×S×S floats, left then right (preproc's output). Fills joints_m,
  // limb_directions, valid and confidence of `out`.
  virtual void estimate(const float* input, PoseFrame& out) = 0;
};

// Where poses go: publishers, recorders. Must not block (enqueue and return).
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual void publish(const std::shared_ptr<const PoseFrame>& pose) = 0;
  virtual void publish_status(const PipelineStatus& status) = 0;
  // The viewer's preview of what the network saw: asked after each pose; a sink that answers
  // true (it rate-limits itself) gets the frame's PreviewFrame. The default wants none, so the
  // images are encoded only while someone looks.
  virtual bool wants_preview(int64_t capture_ns) {
    (void)capture_ns;
    return false;
  }
  virtual void publish_preview(const std::shared_ptr<const PreviewFrame>& preview) {
    (void)preview;
  }
};

struct PipelineConfig {
  int frame_timeout_ms = 100;   // how long a stage waits before checking for stop/status
  int status_period_ms = 1000;  // status messages to sinks, STATUS= to systemd, log line
  int latency_window = 1024;    // samples for the p50/p99 latency
  int pose_pool = 8;            // PoseFrames in circulation (publishers hold a few)
  // Frames in a row whose processing may throw (the network, preprocessing, a sink) before the
  // pipeline gives up with state "failed"; a single bad frame is counted and skipped.
  int max_consecutive_errors = 30;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

class Pipeline {
 public:
  Pipeline(capture::FrameSource& source, preproc::StereoPreprocessor& preprocessor,
           PoseModel& model, std::vector<PoseSink*> sinks, const PipelineConfig& config,
           SystemdNotifier* notifier = nullptr);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  // Threaded mode. start() starts the source; stop() stops capture, lets inference finish the
  // frame it has, and joins both threads. The source's start errors are returned.
  capture::StartResult start();
  void stop();
  bool running() const { return running_.load(); }
  // Returns when the source reports end of stream (replay), the pipeline fails, or stop() is
  // called elsewhere.
  void wait_until_finished();
  // True once a stage has failed for good (state "failed"): the source threw or reported an
  // error, or max_consecutive_errors frames in a row failed. failure() says why.
  bool failed() const { return failed_.load(); }
  std::string failure() const;

  // Stepped mode: one frame through every stage in the caller's thread.
  enum class StepResult { kPose, kTimeout, kNoSignal, kEndOfStream, kError, kRejected };
  StepResult step(std::chrono::nanoseconds timeout);

  PipelineStatus status() const;
  uint64_t poses_published() const { return published_.load(); }
  // Where down comes from (none: every pose camera-only). Set before start(); not owned.
  void set_gravity_source(GravitySource* gravity) { gravity_ = gravity; }
  // Poses that went out without down while a gravity source was set.
  uint64_t poses_without_down() const { return without_down_.load(); }

 private:
  void capture_loop();
  void inference_loop();
  // The stages, shared by both modes.
  bool process(capture::StereoFrame&& frame);        // false: frame rejected or failed (counted)
  bool process_frame(capture::StereoFrame&& frame);  // process() without the exception guard
  void maybe_report(int64_t now_ns, bool force = false);
  void maybe_preview(const PoseFrame& pose);
  // Counts a pose without down and logs (rate-limited) when down goes or comes back.
  void note_gravity(uint64_t sequence, bool known, int64_t now_ns);
  void note_capture_status(const capture::NextResult& result);
  // A frame whose processing threw: counted, logged (rate-limited), and after
  // max_consecutive_errors in a row the pipeline fails.
  void note_frame_error(uint64_t sequence, const char* what);
  void fail(const std::string& why);

  capture::FrameSource& source_;
  preproc::StereoPreprocessor& preprocessor_;
  PoseModel& model_;
  std::vector<PoseSink*> sinks_;
  PipelineConfig config_;
  SystemdNotifier* notifier_;
  GravitySource* gravity_ = nullptr;
  std::atomic<uint64_t> without_down_{0};
  bool had_down_ = true;  // inference thread: the last pose's, to log changes once
  log::Limiter gravity_log_;

  NewestWinsSlot<capture::StereoFrame> slot_;
  std::vector<float> input_;                                // 2×3×S×S, reused every frame
  PoseFramePool poses_;                                     // handed back by the last holder
  std::vector<char> preview_wanted_;                        // per sink, for the current frame
  cv::Mat preview_image_;                                   // scratch of maybe_preview()
  std::unique_ptr<capture::MjpegEncoder> preview_encoder_;  // made on the first preview
  std::vector<uint8_t> preview_jpeg_;

  std::thread capture_thread_;
  std::thread inference_thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> end_of_stream_{false};
  std::atomic<bool> no_signal_{false};
  // Set by every loss of signal, cleared by the report that carries it: a client learns of an
  // unplug even when the signal came back before the next periodic report.
  std::atomic<bool> no_signal_unreported_{false};
  std::atomic<int64_t> capture_heartbeat_ns_{0};
  std::atomic<uint64_t> frames_in_{0};
  std::atomic<uint64_t> published_{0};
  std::atomic<uint64_t> rejected_{0};
  std::atomic<uint64_t> errors_{0};  // frames whose processing threw
  std::atomic<bool> failed_{false};
  int consecutive_errors_ = 0;  // inference thread
  log::Limiter reject_log_;     // inference thread
  log::Limiter error_log_;      // inference thread

  // Inference-thread state for reports.
  LatencyWindow latency_;
  RateMeter rate_in_;
  RateMeter rate_out_;
  uint64_t frames_in_reported_ = 0;
  int64_t last_report_ns_ = 0;
  std::string last_reported_state_;  // a change of state is reported at once

  mutable std::mutex status_mutex_;
  PipelineStatus status_;
  std::string failure_;  // under status_mutex_
  std::mutex finished_mutex_;
  std::condition_variable finished_cv_;
};

// CLOCK_MONOTONIC now, in nanoseconds (the clock of V4L2 timestamps): core's.
using ego3dpose::monotonic_now_ns;

}  // namespace ego3dpose::pipeline
