#include <algorithm>

#include <ego3dpose/core/imu_tracker.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/gravity_source.hpp>

namespace ego3dpose::pipeline {

RecordedGravity::RecordedGravity(const std::vector<ImuSample>& imu,
                                 const std::vector<int64_t>& frame_times_ns, std::string name,
                                 AttitudeConfig attitude, int64_t lookahead_ns)
    : times_ns_(frame_times_ns), name_(std::move(name)) {
  std::sort(times_ns_.begin(), times_ns_.end());
  downs_.resize(times_ns_.size());
  ImuTracker tracker(attitude);
  size_t next = 0;
  for (size_t i = 0; i < times_ns_.size(); ++i) {
    while (next < imu.size() && imu[next].t_ns <= times_ns_[i] + lookahead_ns)
      tracker.add(imu[next++]);
    const GravityAtFrame g = tracker.at(times_ns_[i]);
    if (g.valid) downs_[i] = g.down_in_device;
  }
}

std::optional<Eigen::Vector3d> RecordedGravity::down_in_device(const capture::StereoFrame& frame) {
  const auto it = std::lower_bound(times_ns_.begin(), times_ns_.end(), frame.recorded_ns);
  if (it == times_ns_.end() || *it != frame.recorded_ns) return std::nullopt;
  return downs_[static_cast<size_t>(it - times_ns_.begin())];
}

size_t RecordedGravity::frames_with_down() const {
  return static_cast<size_t>(
      std::count_if(downs_.begin(), downs_.end(), [](const auto& d) { return d.has_value(); }));
}

LiveGravity::LiveGravity(capture::IioSyscalls& sys, capture::IioImuOptions options,
                         const Eigen::Matrix3d& R_device_from_imu, AttitudeConfig attitude,
                         int retry_ms)
    : imu_(sys, std::move(options)),
      R_device_from_imu_(R_device_from_imu),
      retry_ms_(retry_ms),
      tracker_(attitude) {
  thread_ = std::thread([this] { run(); });
}

LiveGravity::~LiveGravity() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void LiveGravity::run() {
  auto log = log::get("pipeline");
  bool was_connected = false;
  std::string last_logged;
  std::vector<ImuSample> samples;
  for (;;) {
    {
      std::lock_guard lock(mutex_);
      if (stopping_) break;
    }
    if (!imu_.started()) {
      const capture::IoStatus status = imu_.start();
      if (!status.ok()) {
        if (status.message != last_logged) {
          log->warn("IMU: {}; poses go on without down, retrying every {} ms", status.message,
                    retry_ms_);
          last_logged = status.message;
        }
        std::unique_lock lock(mutex_);
        stats_.connected = false;
        stats_.last_error = status.message;
        if (was_connected) ++stats_.losses;
        was_connected = false;
        wake_.wait_for(lock, std::chrono::milliseconds(retry_ms_), [this] { return stopping_; });
        continue;
      }
      log->info("IMU: reading {}", imu_.info().describe());
      last_logged.clear();
      std::lock_guard lock(mutex_);
      name_ = "the IMU " + imu_.info().describe();
      stats_.connected = true;
      was_connected = true;
    }
    samples.clear();
    const capture::IoStatus status = imu_.read(50, samples);
    std::lock_guard lock(mutex_);
    for (ImuSample& sample : samples) {
      sample.accel_m_s2 = R_device_from_imu_ * sample.accel_m_s2;
      sample.gyro_rad_s = R_device_from_imu_ * sample.gyro_rad_s;
      tracker_.add(sample);
    }
    stats_.samples = imu_.stats().samples;
    stats_.rejected = imu_.stats().rejected + tracker_.rejected();
    if (!status.ok()) {
      log->warn("IMU lost: {}; poses go on without down until it is back", status.message);
      last_logged = status.message;
      stats_.connected = false;
      stats_.last_error = status.message;
      ++stats_.losses;
      was_connected = false;
    }
  }
}

std::optional<Eigen::Vector3d> LiveGravity::down_in_device(const capture::StereoFrame& frame) {
  std::lock_guard lock(mutex_);
  const GravityAtFrame g = tracker_.at(frame.timestamp_ns);
  if (!g.valid) return std::nullopt;
  return g.down_in_device;
}

std::string LiveGravity::describe() const {
  std::lock_guard lock(mutex_);
  return name_;
}

LiveGravity::Stats LiveGravity::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

std::map<std::string, uint64_t> LiveGravity::counters() const {
  const Stats s = stats();
  return {{"connected", s.connected ? 1 : 0},
          {"samples", s.samples},
          {"rejected", s.rejected},
          {"losses", s.losses}};
}

}  // namespace ego3dpose::pipeline
