#pragma once
// A head-mounted stereo rig: two cameras, the transform between them, and a device frame.
//
// Rig files (YAML, config/rigs/) hold calibration only; tuning lives in the daemon config.
// Thread contract: immutable after loading; safe to read from any thread.

#include <memory>
#include <string>

#include <Eigen/Geometry>

#include <ego3dpose/core/camera.hpp>

namespace ego3dpose {

struct StereoRig {
  std::string name;
  std::unique_ptr<CameraModel> left;
  std::unique_ptr<CameraModel> right;
  // Device frame: the frame a headset reports its pose in (see the rig file's comment).
  Eigen::Isometry3d T_device_from_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_device_from_right = Eigen::Isometry3d::Identity();

  Eigen::Isometry3d T_left_from_right() const {
    return T_device_from_left.inverse() * T_device_from_right;
  }
  double baseline_m() const { return T_left_from_right().translation().norm(); }

  StereoRig() = default;
  StereoRig(const StereoRig& other);
  StereoRig& operator=(const StereoRig& other);
  StereoRig(StereoRig&&) noexcept = default;
  StereoRig& operator=(StereoRig&&) noexcept = default;
};

// Loads a rig file. Relative calibration paths inside it are resolved against the rig file's
// folder. Throws ConfigError naming the file and key on any problem.
StereoRig load_rig(const std::string& path);

// Writes a rig file (atomically: temp file, then rename) with both cameras inline.
void save_rig(const StereoRig& rig, const std::string& path);

}  // namespace ego3dpose
