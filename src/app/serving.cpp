#include "serving.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include <ego3dpose/core/clock.hpp>

namespace ego3dpose::app {

namespace {
// Further from the pelvis than any joint of a standing, reaching or lying adult gets (a 2.1 m
// person's raised fingertips are ~1.3 m away): beyond it the network output is not a body.
constexpr float kMaxJointDistanceM = 2.5f;
}  // namespace

std::optional<std::string> implausible_pose(const PoseFrame& pose) {
  for (size_t j = 0; j < pose.joints_m.size() / 3; ++j) {
    const float x = pose.joints_m[3 * j], y = pose.joints_m[3 * j + 1],
                z = pose.joints_m[3 * j + 2];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      return fmt::format("joint {} is not finite", j);
    }
    const float distance = std::sqrt(x * x + y * y + z * z);
    if (distance > kMaxJointDistanceM) {
      return fmt::format("joint {} is {:.1f} m from the pelvis", j, distance);
    }
  }
  for (float v : pose.limb_directions) {
    if (!std::isfinite(v)) return std::string("a limb direction is not finite");
  }
  if (!std::isfinite(pose.confidence)) return std::string("the confidence is not finite");
  return std::nullopt;
}

void EstimatorModel::estimate(const float* input, PoseFrame& out) {
  // The capture time orders a temporal lifter's history (PoseEstimator::reset_history).
  model::LifterContext context;
  out.down_joints = PoseFrame::nan_down();
  if (left_from_device_ && out.has_down()) {
    const Eigen::Vector3d down(static_cast<double>(out.down_device[0]),
                               static_cast<double>(out.down_device[1]),
                               static_cast<double>(out.down_device[2]));
    context.down_left = (*left_from_device_ * down).normalized().cast<float>();
    for (int k = 0; k < 3; ++k)
      out.down_joints[static_cast<size_t>(k)] = (*context.down_left)[k];
  }
  context.height_m = height_m_;
  const model::PoseEstimate e = estimator_.estimate(input, false, out.times.capture_ns, context);
  std::copy_n(e.joints_m.begin(), std::min(e.joints_m.size(), out.joints_m.size()),
              out.joints_m.begin());
  std::copy_n(e.limb_directions.begin(),
              std::min(e.limb_directions.size(), out.limb_directions.size()),
              out.limb_directions.begin());
  out.joints_2d_px = PoseFrame::nan_joints_2d();
  std::copy_n(e.joints_2d_px.begin(), std::min(e.joints_2d_px.size(), out.joints_2d_px.size()),
              out.joints_2d_px.begin());
  out.valid = true;
  out.joint_error_mm = PoseFrame::nan_per_joint();
  out.joint_confidence = PoseFrame::nan_per_joint();
  std::copy_n(e.joint_error_mm.begin(),
              std::min(e.joint_error_mm.size(), out.joint_error_mm.size()),
              out.joint_error_mm.begin());
  std::copy_n(e.joint_confidence.begin(),
              std::min(e.joint_confidence.size(), out.joint_confidence.size()),
              out.joint_confidence.begin());
  // With the model's joint error tables, the pose's confidence is its joints' mean. Without, the
  // limb path's: it is trained to output unit vectors, and how far their norms stray from 1 is
  // the only confidence-like signal the released network has (reference §10.4): 1 for unit
  // norms, falling off as e^(−4·|‖v‖ − 1|), averaged over the limbs.
  float confidence = 1.0f;
  if (!e.joint_confidence.empty()) {
    confidence = std::accumulate(e.joint_confidence.begin(), e.joint_confidence.end(), 0.0f) /
                 static_cast<float>(e.joint_confidence.size());
  } else if (!e.limb_norms.empty()) {
    float sum = 0.0f;
    for (float n : e.limb_norms)
      sum += std::exp(-std::abs(n - 1.0f) * 4.0f);
    confidence = sum / static_cast<float>(e.limb_norms.size());
  }
  out.confidence = confidence;
  if (const auto why = implausible_pose(out)) {
    out.valid = false;
    out.confidence = 0.0f;
    std::string suffix;
    if (invalid_log_.allow(monotonic_now_ns(), suffix)) {
      log::get("model")->warn("frame {}: the network's pose is not a body ({}); sent as invalid{}",
                              out.sequence, *why, suffix);
    }
  }
  if (smoother_) smoother_->apply(out);
}

void EstimatorModel::set_wearer(const StereoRig& rig, double height_m) {
  left_from_device_ = rig.T_device_from_left.rotation().transpose();
  height_m_.reset();
  if (height_m > 0.0) height_m_ = static_cast<float>(height_m);
}

std::optional<std::string> lifter_rig_mismatch(const model::LifterGeometry& trained,
                                               const model::LifterGeometry& given,
                                               const std::string& model_name,
                                               const std::string& rig_name) {
  const double degrees = trained.max_ray_angle(given) * 180.0 / M_PI;
  const double offset_mm =
      1000.0 * static_cast<double>((trained.right_origin_m - given.right_origin_m).norm());
  if (degrees <= 0.5 && offset_mm <= 5.0) return std::nullopt;
  return fmt::format(
      "model {} was trained for other cameras than rig '{}': rays differ by up to {:.1f} degrees "
      "and the right camera is {:.0f} mm from where the model expects it; its 3D poses will be "
      "off until it is trained for this rig (docs/own-headset.md, scripts/finetune_rig.sh)",
      model_name, rig_name, degrees, offset_mm);
}

}  // namespace ego3dpose::app
