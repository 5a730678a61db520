#pragma once
// Rendered stereo views of a calibration target through a known rig, for calibration tests.
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/calib/target.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/sim/planar_target.hpp>

namespace ego3dpose::test {

// A stereo rig of two Kannala–Brandt cameras: square images of `size` pixels, the image circle
// touching the image's sides at `fov_deg`, a little distortion, cameras `baseline_m` apart,
// pitched down by `pitch_deg` and toed in by `toe_in_deg` each.
inline StereoRig make_test_rig(int size, double fov_deg, double baseline_m, double pitch_deg,
                               double toe_in_deg) {
  StereoRig rig;
  rig.name = "test-rig";
  auto camera = [&](double centre_shift) {
    KannalaBrandtCamera::Params p;
    p.width = size;
    p.height = size;
    p.k1 = 0.02;
    p.k2 = -0.004;
    const double half = 0.5 * fov_deg * M_PI / 180.0;
    const double t2 = half * half;
    const double distorted = half * (1.0 + t2 * (p.k1 + t2 * p.k2));
    p.image_circle_radius = 0.5 * size - 1.0;
    p.fx = p.image_circle_radius / distorted;
    p.fy = p.fx * 1.002;
    p.cx = 0.5 * (size - 1) + centre_shift;
    p.cy = 0.5 * (size - 1) - 0.5 * centre_shift;
    return std::make_unique<KannalaBrandtCamera>(p);
  };
  rig.left = camera(1.5);
  rig.right = camera(-2.0);
  const double pitch = pitch_deg * M_PI / 180.0;
  const double toe = toe_in_deg * M_PI / 180.0;
  const Eigen::Matrix3d down =
      Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitX()).toRotationMatrix();
  rig.T_device_from_left.linear() =
      Eigen::AngleAxisd(toe, Eigen::Vector3d::UnitY()).toRotationMatrix() * down;
  rig.T_device_from_left.translation() = Eigen::Vector3d(-0.5 * baseline_m, 0.0, 0.0);
  rig.T_device_from_right.linear() =
      Eigen::AngleAxisd(-toe, Eigen::Vector3d::UnitY()).toRotationMatrix() * down;
  rig.T_device_from_right.translation() = Eigen::Vector3d(0.5 * baseline_m, 0.002, -0.001);
  return rig;
}

struct RenderedPair {
  cv::Mat left;
  cv::Mat right;
  Eigen::Isometry3d T_left_from_target;
};

// `count` poses of the target in front of the left camera, rendered through both cameras.
inline std::vector<RenderedPair> render_target_views(const StereoRig& rig,
                                                     const calib::CalibrationTarget& target,
                                                     int count, const sim::TargetPoseRange& range,
                                                     uint64_t seed, double noise_std = 1.5) {
  constexpr int kPixelsPerSquare = 48;
  const sim::PlanarTarget planar = sim::printed_target(target.draw(kPixelsPerSquare, 1),
                                                       target.spec().square_m, kPixelsPerSquare, 1);
  std::vector<RenderedPair> pairs;
  const auto poses =
      sim::random_target_poses(count, target.width_m(), target.height_m(), range, seed);
  for (size_t i = 0; i < poses.size(); ++i) {
    sim::PlanarRenderOptions options;
    options.noise_std = noise_std;
    options.seed = seed * 1000 + 2 * i;
    const auto images = sim::render_planar_target_stereo(rig, poses[i], planar, options);
    pairs.push_back({images[0], images[1], poses[i]});
  }
  return pairs;
}

}  // namespace ego3dpose::test
