#include <fmt/format.h>
#include <opencv2/core.hpp>

#include <ego3dpose/pipeline/synthetic_source.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace ego3dpose::pipeline {
namespace {

std::unique_ptr<CameraModel> input_camera(const CameraModel& native, int size) {
  return native.transformed(preproc::plan_egocap_crop(native, size, false).source_to_output, size,
                            size);
}

capture::Pacer::Options pacing(double rate_hz) {
  capture::Pacer::Options o;
  o.mode = rate_hz > 0 ? capture::Pacer::Mode::kFixedRate : capture::Pacer::Mode::kAsFastAsPossible;
  o.rate_hz = rate_hz > 0 ? rate_hz : 30.0;
  return o;
}

}  // namespace

SyntheticSource::SyntheticSource(const sim::SynthConfig& config, const StereoRig& rig,
                                 const Options& options, capture::Clock& clock)
    : options_(options), pacer_(clock, pacing(options.rate_hz)) {
  render_rig_ = rig;
  render_rig_.name = rig.name + "-" + std::to_string(options.image_size);
  render_rig_.left = input_camera(*rig.left, options.image_size);
  render_rig_.right = input_camera(*rig.right, options.image_size);
  sim::SynthConfig c = config;
  c.augment = false;  // a live stream looks like one camera, not a shuffled dataset
  c.frame_stride = 1;
  generator_ = std::make_unique<sim::SynthGenerator>(c, rig, render_rig_.left->clone(),
                                                     render_rig_.right->clone(), options.seed);
  // The generator may move the cameras (baseline option): keep the rig it films with.
  render_rig_.T_device_from_left = generator_->rig().T_device_from_left;
  render_rig_.T_device_from_right = generator_->rig().T_device_from_right;
}

SyntheticSource::~SyntheticSource() {
  stop();
}

capture::StartResult SyntheticSource::start() {
  const int s = options_.image_size;
  // Two buffers per pair for every pair in flight, plus the one being rendered.
  pool_ = std::make_unique<capture::FramePool>(2 * (options_.frames_in_flight + 2), s, s, CV_8UC3);
  sequence_ = generator_->make_sequence(sequence_index_);
  frame_ = 0;
  scheduled_ = false;
  return {};
}

void SyntheticSource::stop() {}

capture::NextResult SyntheticSource::next(std::chrono::nanoseconds timeout) {
  capture::NextResult r;
  capture::Clock& clock = pacer_.clock();
  if (!scheduled_) {
    due_ns_ = pacer_.schedule();
    scheduled_ = true;
  }
  if (!pacer_.wait(due_ns_, clock.now_ns() + timeout.count())) {
    r.status = capture::FrameStatus::kTimeout;
    return r;
  }
  scheduled_ = false;
  if (frame_ >= sequence_.frame_indices.size()) {
    // An endless stream: the next planned sequence (another motion, subject and scene).
    sequence_ = generator_->make_sequence(++sequence_index_);
    frame_ = 0;
  }
  capture::PoolLease left = pool_->acquire(), right = pool_->acquire();
  if (!left || !right) {
    pool_exhausted_.fetch_add(1, std::memory_order_relaxed);
    r.status = capture::FrameStatus::kTimeout;
    return r;
  }
  last_ = generator_->render_frame(sequence_, frame_++, false, false);
  last_.images[0].copyTo(left.image());
  last_.images[1].copyTo(right.image());
  r.status = capture::FrameStatus::kOk;
  r.frame.left = left.image();
  r.frame.right = right.image();
  r.frame.timestamp_ns = due_ns_;
  r.frame.eye_timestamp_ns = {due_ns_, due_ns_};
  r.frame.sequence = delivered_++;
  r.frame.eye_sequence = {static_cast<uint32_t>(r.frame.sequence),
                          static_cast<uint32_t>(r.frame.sequence)};
  r.frame.leases[0] = std::move(left);
  r.frame.leases[1] = std::move(right);
  delivered_count_.fetch_add(1, std::memory_order_relaxed);
  return r;
}

capture::DropCounters SyntheticSource::counters() const {
  capture::DropCounters c;
  c.delivered = delivered_count_.load(std::memory_order_relaxed);
  c.pool_exhausted = pool_exhausted_.load(std::memory_order_relaxed);
  return c;
}

std::string SyntheticSource::describe() const {
  return fmt::format("synthetic {}x{} at {} Hz (seed {})", options_.image_size, options_.image_size,
                     options_.rate_hz, options_.seed);
}

}  // namespace ego3dpose::pipeline
