#pragma once
// Smooth head trajectories with known IMU readings, for the IMU and attitude tests.

#include <cmath>

#include <ego3dpose/core/imu.hpp>

namespace ego3dpose::test {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDeg = kPi / 180.0;

inline Eigen::Quaterniond yaw_pitch_roll(double yaw, double pitch, double roll) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
}

// Fast head turns while walking: yaw ±70° at 1 Hz (peaks of 440 °/s), pitch ±35° at 0.8 Hz about
// 20° down, roll ±10° at 0.6 Hz; the head bobs 3 cm at 2 Hz and sways 20 cm at 0.5 Hz.
inline Trajectory fast_head_turns() {
  return [](int64_t t_ns) {
    const double t = static_cast<double>(t_ns) * 1e-9;
    DevicePose pose;
    pose.R_world_from_device =
        yaw_pitch_roll(70 * kDeg * std::sin(2 * kPi * 1.0 * t),
                       20 * kDeg + 35 * kDeg * std::sin(2 * kPi * 0.8 * t + 0.3),
                       10 * kDeg * std::sin(2 * kPi * 0.6 * t + 1.1));
    pose.p_device_in_world = {0.2 * std::sin(2 * kPi * 0.5 * t), 0.4 * t,
                              1.65 + 0.03 * std::sin(2 * kPi * 2.0 * t)};
    return pose;
  };
}

// Still, with the head pitched `pitch` down (about the device's y axis).
inline Trajectory still(double pitch) {
  return [pitch](int64_t) {
    DevicePose pose;
    pose.R_world_from_device = yaw_pitch_roll(0.3, pitch, 0.0);
    pose.p_device_in_world = {0, 0, 1.7};
    return pose;
  };
}

// The angle between two directions, in degrees.
inline double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDeg;
}

}  // namespace ego3dpose::test
