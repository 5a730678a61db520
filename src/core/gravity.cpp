#include <cmath>
#include <stdexcept>
#include <string>

#include <ego3dpose/core/gravity.hpp>

namespace ego3dpose {

Eigen::Vector3f down_in_camera(const Eigen::Matrix3d& R_world_from_cam) {
  return (R_world_from_cam.transpose() * Eigen::Vector3d(0.0, 0.0, -1.0))
      .normalized()
      .cast<float>();
}

Eigen::Vector3f tilted_down(const Eigen::Vector3f& down, double rms_deg, std::mt19937_64& rng) {
  if (rms_deg <= 0.0) return down;
  // Two axes at right angles to `down`.
  const Eigen::Vector3f a = down.unitOrthogonal();
  const Eigen::Vector3f b = down.cross(a);
  std::normal_distribution<double> component(0.0, rms_deg * M_PI / 180.0 / std::sqrt(2.0));
  const Eigen::Vector3d axis_angle =
      component(rng) * a.cast<double>() + component(rng) * b.cast<double>();
  const double angle = axis_angle.norm();
  if (angle < 1e-12) return down;
  const Eigen::AngleAxisd turn(angle, axis_angle / angle);
  return (turn * down.cast<double>()).normalized().cast<float>();
}

double stature_from_pose(const std::vector<float>& pose_local_m) {
  if (pose_local_m.size() != 16 * 3) {
    throw std::invalid_argument("stature_from_pose: " + std::to_string(pose_local_m.size()) +
                                " values, the UnrealEgo skeleton has 48");
  }
  // Reference §1.1 order: 8/9 thighs (hips), 10/11 calves (knees), 12/13 feet (ankles).
  const auto joint = [&](int j) {
    return Eigen::Vector3d(pose_local_m[static_cast<size_t>(3 * j)],
                           pose_local_m[static_cast<size_t>(3 * j + 1)],
                           pose_local_m[static_cast<size_t>(3 * j + 2)]);
  };
  const double legs = 0.5 * ((joint(8) - joint(10)).norm() + (joint(10) - joint(12)).norm() +
                             (joint(9) - joint(11)).norm() + (joint(11) - joint(13)).norm());
  return legs / kLegShareOfStature;
}

}  // namespace ego3dpose
