#include <algorithm>

#include <ego3dpose/core/imu_tracker.hpp>

namespace ego3dpose {
namespace {

Eigen::Vector3d down_of(const Eigen::Quaterniond& R_world_from_device) {
  return -(R_world_from_device.conjugate() * Eigen::Vector3d::UnitZ());
}

}  // namespace

ImuTracker::ImuTracker(AttitudeConfig config, int64_t stale_after_ns, int64_t history_ns)
    : filter_(config), stale_after_ns_(stale_after_ns), history_ns_(history_ns) {}

void ImuTracker::add(const ImuSample& sample) {
  const AttitudeFilter::Outcome outcome = filter_.update(sample);
  if (outcome == AttitudeFilter::Outcome::kRejected || !filter_.ready()) return;
  if (outcome == AttitudeFilter::Outcome::kInitialised) states_.clear();  // a new track
  states_.push_back({sample.t_ns, filter_.attitude(), filter_.rate_rad_s()});
  while (states_.size() > 2 && states_.back().t_ns - states_.front().t_ns > history_ns_)
    states_.pop_front();
}

GravityAtFrame ImuTracker::at(int64_t t_ns) const {
  GravityAtFrame out;
  if (states_.empty()) return out;
  const State& last = states_.back();
  if (t_ns >= last.t_ns) {
    // Just after the newest sample: carried forward by its rate; beyond `stale_after_ns`, none.
    if (t_ns - last.t_ns > stale_after_ns_) return out;
    const Eigen::Vector3d turn = last.rate * (static_cast<double>(t_ns - last.t_ns) * 1e-9);
    const double angle = turn.norm();
    Eigen::Quaterniond q = last.attitude;
    if (angle > 1e-12) q = q * Eigen::Quaterniond(Eigen::AngleAxisd(angle, turn / angle));
    out = {true, down_of(q), last.rate};
    return out;
  }
  if (t_ns < states_.front().t_ns) return out;  // older than what is kept
  const auto after = std::lower_bound(states_.begin(), states_.end(), t_ns,
                                      [](const State& s, int64_t t) { return s.t_ns < t; });
  if (after->t_ns == t_ns) return {true, down_of(after->attitude), after->rate};
  const State& a = *(after - 1);
  const State& b = *after;
  if (b.t_ns - a.t_ns > stale_after_ns_) return out;  // a hole in the samples around the frame
  const double w = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  out.valid = true;
  out.down_in_device = down_of(a.attitude.slerp(w, b.attitude));
  out.rate_rad_s = (1.0 - w) * a.rate + w * b.rate;
  return out;
}

}  // namespace ego3dpose
