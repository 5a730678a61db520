#include <fmt/format.h>
#include <time.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/capture/mjpeg.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/threads.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/pipeline/systemd_notify.hpp>

namespace ego3dpose::pipeline {

namespace {
constexpr int kPreviewJpegQuality = 80;
}  // namespace

void PipelineConfig::load(ConfigReader& reader) {
  reader.get("frame_timeout_ms", frame_timeout_ms);
  reader.check(frame_timeout_ms >= 1 && frame_timeout_ms <= 10000, "frame_timeout_ms",
               "must be between 1 and 10000");
  reader.get("status_period_ms", status_period_ms);
  reader.check(status_period_ms >= 50 && status_period_ms <= 60000, "status_period_ms",
               "must be between 50 and 60000");
  reader.get("latency_window", latency_window);
  reader.check(latency_window >= 16 && latency_window <= 1000000, "latency_window",
               "must be between 16 and 1000000 samples");
  reader.get("pose_pool", pose_pool);
  reader.check(pose_pool >= 2 && pose_pool <= 1024, "pose_pool", "must be between 2 and 1024");
  reader.get("max_consecutive_errors", max_consecutive_errors);
  reader.check(max_consecutive_errors >= 1 && max_consecutive_errors <= 1000000,
               "max_consecutive_errors", "must be between 1 and 1000000");
}

YAML::Node PipelineConfig::to_yaml() const {
  YAML::Node node;
  node["frame_timeout_ms"] = frame_timeout_ms;
  node["status_period_ms"] = status_period_ms;
  node["latency_window"] = latency_window;
  node["pose_pool"] = pose_pool;
  node["max_consecutive_errors"] = max_consecutive_errors;
  return node;
}

Pipeline::Pipeline(capture::FrameSource& source, preproc::StereoPreprocessor& preprocessor,
                   PoseModel& model, std::vector<PoseSink*> sinks, const PipelineConfig& config,
                   SystemdNotifier* notifier)
    : source_(source),
      preprocessor_(preprocessor),
      model_(model),
      sinks_(std::move(sinks)),
      config_(config),
      notifier_(notifier),
      input_(preprocessor.output_floats()),
      poses_(static_cast<size_t>(config.pose_pool)),
      latency_(static_cast<size_t>(config.latency_window)) {
  status_.source = source_.describe();
}

Pipeline::~Pipeline() {
  stop();
}

capture::StartResult Pipeline::start() {
  auto started = source_.start();
  if (!started.ok) return started;
  stop_requested_ = false;
  end_of_stream_ = false;
  failed_ = false;
  consecutive_errors_ = 0;
  running_ = true;
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_.state = "running";
    failure_.clear();
  }
  // Named for top -H and the pipeline benchmark's threading picture; libtorch's OpenMP workers,
  // started from the inference thread, inherit its name.
  capture_thread_ = std::thread([this] {
    set_thread_name("e3p-capture");
    capture_loop();
  });
  inference_thread_ = std::thread([this] {
    set_thread_name("e3p-inference");
    inference_loop();
  });
  return started;
}

void Pipeline::stop() {
  if (!capture_thread_.joinable() && !inference_thread_.joinable()) return;
  stop_requested_ = true;
  if (capture_thread_.joinable()) capture_thread_.join();
  slot_.close();  // inference finishes what it holds, then sees the end of the stream
  if (inference_thread_.joinable()) inference_thread_.join();
  source_.stop();
  running_ = false;
  std::lock_guard<std::mutex> lock(finished_mutex_);
  finished_cv_.notify_all();
}

void Pipeline::wait_until_finished() {
  std::unique_lock<std::mutex> lock(finished_mutex_);
  finished_cv_.wait(lock,
                    [this] { return end_of_stream_.load() || failed_.load() || !running_.load(); });
}

std::string Pipeline::failure() const {
  std::lock_guard<std::mutex> lock(status_mutex_);
  return failure_;
}

void Pipeline::fail(const std::string& why) {
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    if (failure_.empty()) failure_ = why;
  }
  if (!failed_.exchange(true)) log::get("pipeline")->error("pipeline failed: {}", why);
  stop_requested_ = true;  // the capture thread ends; inference finishes with state "failed"
  std::lock_guard<std::mutex> lock(finished_mutex_);
  finished_cv_.notify_all();
}

void Pipeline::note_frame_error(uint64_t sequence, const char* what) {
  errors_.fetch_add(1, std::memory_order_relaxed);
  ++consecutive_errors_;
  std::string suffix;
  if (error_log_.allow(monotonic_now_ns(), suffix)) {
    log::get("pipeline")->error("frame {} failed: {}; skipped{}", sequence, what, suffix);
  }
  if (consecutive_errors_ >= config_.max_consecutive_errors) {
    fail(fmt::format("{} frames in a row failed, the last with: {}", consecutive_errors_, what));
  }
}

void Pipeline::note_capture_status(const capture::NextResult& result) {
  if (result.status == capture::FrameStatus::kNoSignal) {
    if (!no_signal_.exchange(true)) {
      no_signal_unreported_ = true;
      log::get("pipeline")->warn("no signal from {}: {}", source_.describe(), result.message);
    }
  } else if (result.status == capture::FrameStatus::kOk) {
    if (no_signal_.exchange(false))
      log::get("pipeline")->info("signal back from {}", source_.describe());
  }
}

void Pipeline::capture_loop() {
  const auto timeout = std::chrono::milliseconds(config_.frame_timeout_ms);
  while (!stop_requested_.load()) {
    capture_heartbeat_ns_ = monotonic_now_ns();
    capture::NextResult result;
    try {
      result = source_.next(timeout);
    } catch (const std::exception& e) {
      fail(fmt::format("{} threw: {}", source_.describe(), e.what()));
      break;
    }
    note_capture_status(result);
    if (result.status == capture::FrameStatus::kOk) {
      frames_in_.fetch_add(1, std::memory_order_relaxed);
      slot_.put(std::move(result.frame));
    } else if (result.status == capture::FrameStatus::kEndOfStream) {
      break;
    } else if (result.status == capture::FrameStatus::kError) {
      fail(fmt::format("{} failed: {}", source_.describe(), result.message));
      break;
    }
  }
  capture_heartbeat_ns_ = monotonic_now_ns();
  slot_.close();
}

void Pipeline::inference_loop() {
  const auto timeout = std::chrono::milliseconds(config_.frame_timeout_ms);
  for (;;) {
    std::optional<capture::StereoFrame> frame = slot_.take(timeout);
    const int64_t now = monotonic_now_ns();
    if (frame) {
      process(std::move(*frame));
    } else if (slot_.closed()) {
      break;
    }
    if (failed_.load()) break;
    maybe_report(monotonic_now_ns());
    // Ping the watchdog only while both threads are making progress: a capture thread stuck in
    // an ioctl (it always returns within its timeout otherwise) stops the pings.
    if (notifier_) {
      const int64_t heartbeat_age = now - capture_heartbeat_ns_.load();
      if (heartbeat_age < 2 * 1000000LL * config_.frame_timeout_ms + 1000000000LL) {
        notifier_->watchdog(now);
      }
    }
  }
  end_of_stream_ = true;
  maybe_report(monotonic_now_ns(), true);
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    status_.state = failed_.load() ? "failed" : stop_requested_.load() ? "stopping" : "finished";
  }
  std::lock_guard<std::mutex> lock(finished_mutex_);
  finished_cv_.notify_all();
}

bool Pipeline::process(capture::StereoFrame&& frame) {
  // Any stage may throw (libtorch, OpenCV, a sink): the frame is skipped and counted, and the
  // thread lives on; only a run of failures ends the pipeline (note_frame_error).
  const uint64_t sequence = frame.sequence;
  try {
    const bool published = process_frame(std::move(frame));
    if (published) consecutive_errors_ = 0;
    return published;
  } catch (const std::exception& e) {
    note_frame_error(sequence, e.what());
  } catch (...) {
    note_frame_error(sequence, "unknown exception");
  }
  return false;
}

bool Pipeline::process_frame(capture::StereoFrame&& frame) {
  const int64_t dequeued = monotonic_now_ns();
  int failed_eye = -1;
  const auto status = preprocessor_.run(frame.left, frame.right, preproc::ChannelOrder::kBgr,
                                        input_.data(), &failed_eye);
  if (status != preproc::Status::kOk) {
    rejected_.fetch_add(1, std::memory_order_relaxed);
    std::string suffix;
    if (reject_log_.allow(dequeued, suffix)) {
      const cv::Mat& bad = failed_eye == 0 ? frame.left : frame.right;
      log::get("pipeline")
          ->warn("frame {} rejected ({} eye): {}{}", frame.sequence,
                 failed_eye == 0 ? "left" : "right",
                 preproc::describe(status, bad, preprocessor_.view(failed_eye).plan()), suffix);
    }
    return false;
  }
  const int64_t preprocessed = monotonic_now_ns();
  const uint64_t sequence = frame.sequence;
  const int64_t capture_ns = frame.timestamp_ns;
  std::optional<Eigen::Vector3d> down;
  if (gravity_ != nullptr) down = gravity_->down_in_device(frame);
  frame = capture::StereoFrame{};  // give the buffers back before the (slow) network runs

  std::shared_ptr<PoseFrame> pose = poses_.acquire();
  pose->sequence = sequence;
  // A pooled pose still holds its last frame's: what the model fills is unknown until it does.
  pose->down_device = PoseFrame::nan_down();
  pose->down_joints = PoseFrame::nan_down();
  pose->joint_error_mm = PoseFrame::nan_per_joint();
  pose->joint_confidence = PoseFrame::nan_per_joint();
  if (down) {
    for (int k = 0; k < 3; ++k)
      pose->down_device[static_cast<size_t>(k)] = static_cast<float>((*down)[k]);
  }
  if (gravity_ != nullptr) note_gravity(sequence, down.has_value(), dequeued);
  pose->times = StageTimes{};
  pose->times.capture_ns = capture_ns;
  pose->times.dequeued_ns = dequeued;
  pose->times.preprocessed_ns = preprocessed;
  model_.estimate(input_.data(), *pose);
  pose->times.inferred_ns = monotonic_now_ns();
  pose->times.published_ns = monotonic_now_ns();
  std::shared_ptr<const PoseFrame> shared = pose;
  for (PoseSink* sink : sinks_)
    sink->publish(shared);
  latency_.add(pose->times.published_ns - capture_ns);
  rate_out_.tick();
  published_.fetch_add(1, std::memory_order_relaxed);
  maybe_preview(*pose);  // after the pose is out: the JPEG encoding does not delay it
  return true;
}

void Pipeline::note_gravity(uint64_t sequence, bool known, int64_t now_ns) {
  if (!known) without_down_.fetch_add(1, std::memory_order_relaxed);
  if (known == had_down_) return;
  had_down_ = known;
  std::string suffix;
  if (!gravity_log_.allow(now_ns, suffix)) return;
  if (known) {
    log::get("pipeline")
        ->info("frame {}: {} says where down is again; poses use it{}", sequence,
               gravity_->describe(), suffix);
  } else {
    log::get("pipeline")
        ->warn(
            "frame {}: {} has no down for this frame (no IMU sample near it); poses go on "
            "camera-only until it has{}",
            sequence, gravity_->describe(), suffix);
  }
}

void Pipeline::maybe_preview(const PoseFrame& pose) {
  preview_wanted_.resize(sinks_.size());
  bool any = false;
  for (size_t i = 0; i < sinks_.size(); ++i) {
    preview_wanted_[i] = sinks_[i]->wants_preview(pose.times.capture_ns) ? 1 : 0;
    any = any || preview_wanted_[i] != 0;
  }
  if (!any) return;
  auto preview = std::make_shared<PreviewFrame>();
  preview->sequence = pose.sequence;
  preview->capture_ns = pose.times.capture_ns;
  const int size = preprocessor_.view(0).plan().output_size;
  preview->width = preview->height = size;
  preview->joints_2d_px = pose.joints_2d_px;
  // libjpeg-turbo directly (the capture module's encoder), not cv::imencode, whose codec lookup
  // goes through GDAL on Debian's OpenCV.
  if (!preview_encoder_) preview_encoder_ = std::make_unique<capture::MjpegEncoder>();
  preview_jpeg_.resize(capture::MjpegEncoder::max_size(size, size));
  for (int eye = 0; eye < 2; ++eye) {
    const size_t offset = static_cast<size_t>(eye) * preprocessor_.floats_per_view();
    preproc::view_to_image(input_.data() + offset, size, preprocessor_.view(eye).config(),
                           preview_image_);
    const size_t bytes = preview_encoder_->encode(preview_image_, kPreviewJpegQuality,
                                                  preview_jpeg_.data(), preview_jpeg_.size());
    std::string& jpeg = eye == 0 ? preview->left_jpeg : preview->right_jpeg;
    jpeg.assign(preview_jpeg_.begin(), preview_jpeg_.begin() + static_cast<std::ptrdiff_t>(bytes));
  }
  const std::shared_ptr<const PreviewFrame> shared = preview;
  for (size_t i = 0; i < sinks_.size(); ++i) {
    if (preview_wanted_[i]) sinks_[i]->publish_preview(shared);
  }
}

void Pipeline::maybe_report(int64_t now_ns, bool force) {
  const bool missed_no_signal = no_signal_unreported_.exchange(false);
  const char* state = failed_.load()                          ? "failed"
                      : stop_requested_.load()                ? "stopping"
                      : end_of_stream_.load()                 ? "finished"
                      : no_signal_.load() || missed_no_signal ? "no_signal"
                                                              : "running";
  // Periodic, except that a new state goes out at once. (A latched no-signal dropped here was
  // already reported: the last report said no_signal too.)
  if (!force && state == last_reported_state_ &&
      now_ns - last_report_ns_ < 1000000LL * config_.status_period_ms) {
    return;
  }
  const bool same_state = state == last_reported_state_;
  last_reported_state_ = state;
  const bool first = last_report_ns_ == 0;
  last_report_ns_ = now_ns;
  const uint64_t in = frames_in_.load(std::memory_order_relaxed);
  rate_in_.tick(in - frames_in_reported_);
  frames_in_reported_ = in;

  PipelineStatus s;
  s.time_ns = now_ns;
  s.source = source_.describe();
  s.state = state;
  s.frames_in_per_s = rate_in_.rate_per_s(now_ns);
  s.frames_out_per_s = rate_out_.rate_per_s(now_ns);
  s.latency_p50_ms = latency_.percentile_ms(50);
  s.latency_p99_ms = latency_.percentile_ms(99);
  const capture::DropCounters c = source_.counters();
  s.drops["stale"] = slot_.dropped() + c.stale;
  s.drops["unpaired"] = c.unpaired;
  s.drops["corrupt"] = c.corrupt;
  s.drops["wrong_size"] = c.wrong_size + rejected_.load(std::memory_order_relaxed);
  s.drops["bad_timestamp"] = c.bad_timestamp;
  s.drops["driver"] = c.driver;
  s.drops["pool_exhausted"] = c.pool_exhausted;
  s.drops["reconnects"] = c.reconnects;
  s.drops["errors"] = errors_.load(std::memory_order_relaxed);
  if (gravity_ != nullptr) {
    s.imu = gravity_->counters();
    s.imu["poses_without_down"] = without_down_.load(std::memory_order_relaxed);
  }
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    s.clients = status_.clients;
    status_ = s;
  }
  for (PoseSink* sink : sinks_)
    sink->publish_status(s);
  if (first && !force) return;  // the first report only starts the rate intervals
  // A forced report of a state already logged (the last one after "stopping" or "finished")
  // brings the clients' counters up to date without a second line in the log.
  if (force && same_state && !first) return;
  const std::string line = fmt::format(
      "{}: {:.1f} fps in, {:.1f} fps out, latency p50 {:.1f} ms p99 {:.1f} ms, "
      "drops: stale {}, unpaired {}, corrupt {}",
      s.state, s.frames_in_per_s, s.frames_out_per_s, s.latency_p50_ms, s.latency_p99_ms,
      s.drops["stale"], s.drops["unpaired"], s.drops["corrupt"]);
  log::get("pipeline")->info("{}", line);
  if (notifier_) notifier_->status(line);
}

PipelineStatus Pipeline::status() const {
  std::lock_guard<std::mutex> lock(status_mutex_);
  return status_;
}

Pipeline::StepResult Pipeline::step(std::chrono::nanoseconds timeout) {
  capture::NextResult result = source_.next(timeout);
  note_capture_status(result);
  switch (result.status) {
    case capture::FrameStatus::kOk:
      frames_in_.fetch_add(1, std::memory_order_relaxed);
      if (process(std::move(result.frame))) return StepResult::kPose;
      return failed_.load() ? StepResult::kError : StepResult::kRejected;
    case capture::FrameStatus::kTimeout:
      return StepResult::kTimeout;
    case capture::FrameStatus::kNoSignal:
      return StepResult::kNoSignal;
    case capture::FrameStatus::kEndOfStream:
      end_of_stream_ = true;
      maybe_report(monotonic_now_ns(), true);
      return StepResult::kEndOfStream;
    case capture::FrameStatus::kError:
      return StepResult::kError;
  }
  return StepResult::kError;
}

}  // namespace ego3dpose::pipeline
