#include <cmath>

#include <ego3dpose/core/attitude.hpp>

namespace ego3dpose {
namespace {

bool finite(const Eigen::Vector3d& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

// exp of a body-frame rotation vector, as a quaternion.
Eigen::Quaterniond exp_map(const Eigen::Vector3d& rotation) {
  const double angle = rotation.norm();
  if (angle < 1e-12)
    return Eigen::Quaterniond(1.0, 0.5 * rotation.x(), 0.5 * rotation.y(), 0.5 * rotation.z())
        .normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation / angle));
}

}  // namespace

AttitudeFilter::AttitudeFilter(AttitudeConfig config) : config_(config) {}

Eigen::Vector3d AttitudeFilter::down_in_device() const {
  return -(q_.conjugate() * Eigen::Vector3d::UnitZ());
}

bool AttitudeFilter::level_from(const Eigen::Vector3d& accel) {
  const double norm = accel.norm();
  if (std::abs(norm / kGravity - 1.0) > config_.accel_band) return false;
  // The rotation taking the measured "up" (device frame) to the world's z, heading 0.
  q_ = Eigen::Quaterniond::FromTwoVectors(accel / norm, Eigen::Vector3d::UnitZ());
  return true;
}

AttitudeFilter::Outcome AttitudeFilter::update(const ImuSample& sample) {
  if (!finite(sample.gyro_rad_s) || !finite(sample.accel_m_s2) ||
      (have_last_ && sample.t_ns <= last_t_ns_)) {
    ++rejected_;
    return Outcome::kRejected;
  }
  const double dt = have_last_ ? static_cast<double>(sample.t_ns - last_t_ns_) * 1e-9 : 0.0;
  const bool gap = have_last_ && dt > config_.max_gap_s;
  have_last_ = true;
  last_t_ns_ = sample.t_ns;
  rate_ = sample.gyro_rad_s - bias_;
  if (!initialised_ || gap) {
    if (gap) ++gaps_;
    // Over a gap the gyroscope says nothing: level again (the bias is kept).
    if (level_from(sample.accel_m_s2)) {
      if (!initialised_) start_t_ns_ = sample.t_ns;
      initialised_ = true;
      return Outcome::kInitialised;
    }
    if (!initialised_) return Outcome::kUpdated;  // moving at start: wait for a calm sample
  }
  Eigen::Vector3d correction = Eigen::Vector3d::Zero();
  const double norm = sample.accel_m_s2.norm();
  if (std::abs(norm / kGravity - 1.0) <= config_.accel_band) {
    const Eigen::Vector3d up_measured = sample.accel_m_s2 / norm;
    const Eigen::Vector3d up_estimated = q_.conjugate() * Eigen::Vector3d::UnitZ();
    correction = up_measured.cross(up_estimated);
  }
  const bool starting = static_cast<double>(sample.t_ns - start_t_ns_) * 1e-9 < config_.start_s;
  const double kp = starting ? config_.start_kp : config_.kp;
  // The bias is learnt only after the start, when the correction measures the gyro's error
  // rather than the initial levelling.
  if (!starting) bias_ -= config_.ki * correction * dt;
  rate_ = sample.gyro_rad_s - bias_;
  q_ = (q_ * exp_map((rate_ + kp * correction) * dt)).normalized();
  return Outcome::kUpdated;
}

}  // namespace ego3dpose
