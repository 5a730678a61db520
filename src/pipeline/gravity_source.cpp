#include <algorithm>

#include <ego3dpose/core/imu_tracker.hpp>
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

}  // namespace ego3dpose::pipeline
