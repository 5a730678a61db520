// Stereo calibration recovers rendered rigs: targets drawn by the renderer through a known rig,
// detected, calibrated, and compared with the rig they were drawn through (intrinsics, the
// distortion's effect over the whole image circle, baseline, rotation), including a 190° lens
// whose rim sees the target beyond 90° off the axis; bad views are rejected; too few views and
// empty images get clear errors.
#include <cmath>
#include <iostream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <ego3dpose/calib/stereo_calibration.hpp>

#include "support/calibration_views.hpp"

namespace ego3dpose::calib {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Detected {
  std::vector<StereoView> views;
  CameraImageInfo left;
  CameraImageInfo right;
};

Detected detect_all(const CalibrationTarget& target, const std::vector<test::RenderedPair>& pairs) {
  Detected out;
  std::vector<cv::Mat> lefts, rights;
  for (size_t i = 0; i < pairs.size(); ++i) {
    out.views.push_back(
        {"view" + std::to_string(i), target.detect(pairs[i].left), target.detect(pairs[i].right)});
    lefts.push_back(pairs[i].left);
    rights.push_back(pairs[i].right);
  }
  out.left = estimate_image_circle(lefts);
  out.right = estimate_image_circle(rights);
  return out;
}

// Largest pixel distance between two cameras' images of the same rays, over the true camera's
// whole image circle.
double largest_projection_difference(const CameraModel& truth, const CameraModel& estimate) {
  double largest = 0.0;
  for (double theta = 0.0; theta <= truth.max_incidence_angle() + 1e-9; theta += 1.0 * kDeg) {
    for (double phi = 0.0; phi < 2 * M_PI; phi += 10.0 * kDeg) {
      const Eigen::Vector3d ray(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                std::cos(theta));
      largest = std::max(largest, (truth.project(ray).pixel - estimate.project(ray).pixel).norm());
    }
  }
  return largest;
}

void expect_recovers(const StereoRig& truth, const StereoCalibration& result,
                     double projection_tolerance_px) {
  const auto& t_left = dynamic_cast<const KannalaBrandtCamera&>(*truth.left).params();
  const auto& t_right = dynamic_cast<const KannalaBrandtCamera&>(*truth.right).params();
  for (const auto& [t, e] : {std::pair{t_left, result.left}, std::pair{t_right, result.right}}) {
    EXPECT_NEAR(e.fx, t.fx, 0.005 * t.fx);
    EXPECT_NEAR(e.fy, t.fy, 0.005 * t.fy);
    EXPECT_NEAR(e.cx, t.cx, 1.0);
    EXPECT_NEAR(e.cy, t.cy, 1.0);
    EXPECT_NEAR(e.image_circle_radius, t.image_circle_radius, 1.5);
  }
  const double left_difference =
      largest_projection_difference(*truth.left, KannalaBrandtCamera(result.left));
  const double right_difference =
      largest_projection_difference(*truth.right, KannalaBrandtCamera(result.right));
  EXPECT_LT(left_difference, projection_tolerance_px);
  EXPECT_LT(right_difference, projection_tolerance_px);
  const Eigen::Isometry3d T_true = truth.T_left_from_right();
  EXPECT_NEAR(result.T_left_from_right.translation().norm(), truth.baseline_m(), 0.001);
  EXPECT_LT((result.T_left_from_right.translation() - T_true.translation()).norm(), 0.002);
  const double rotation_error =
      Eigen::AngleAxisd(result.T_left_from_right.linear().transpose() * T_true.linear()).angle();
  EXPECT_LT(rotation_error, 0.2 * kDeg);
  EXPECT_LT(result.rms_px, 0.5);
  // The figures docs/own-headset.md quotes.
  std::cout << fmt::format(
      "recovered: fx {:+.3f} / {:+.3f} %, centre {:.2f} / {:.2f} px off, largest projection "
      "difference over the image circle {:.2f} / {:.2f} px, baseline {:+.2f} mm, rotation "
      "{:.3f} deg, RMS {:.3f} px\n",
      100 * (result.left.fx / t_left.fx - 1), 100 * (result.right.fx / t_right.fx - 1),
      std::hypot(result.left.cx - t_left.cx, result.left.cy - t_left.cy),
      std::hypot(result.right.cx - t_right.cx, result.right.cy - t_right.cy), left_difference,
      right_difference, 1e3 * (result.T_left_from_right.translation().norm() - truth.baseline_m()),
      rotation_error / kDeg, result.rms_px);
}

// A 160° rig with toed-in cameras and a checkerboard waved in front of it; rendered and detected
// once for the tests that use it.
struct CheckerboardScene {
  StereoRig rig = test::make_test_rig(640, 160.0, 0.10, 45.0, 3.0);
  CalibrationTarget target{{TargetSpec::Kind::kCheckerboard, 9, 6, 0.03}};
  Detected detected;
  CheckerboardScene() {
    sim::TargetPoseRange range;
    range.max_angle_rad = 55 * kDeg;
    range.min_distance_m = 0.25;
    range.max_distance_m = 0.45;
    detected = detect_all(target, test::render_target_views(rig, target, 18, range, 7));
  }
};
const CheckerboardScene& checkerboard_scene() {
  static const CheckerboardScene scene;
  return scene;
}

TEST(StereoCalibration, RecoversARenderedRigFromACheckerboard) {
  const auto& scene = checkerboard_scene();
  const StereoCalibration result = calibrate_stereo(scene.target, scene.detected.views,
                                                    scene.detected.left, scene.detected.right);
  EXPECT_GE(result.stereo_views_used, 10);
  expect_recovers(scene.rig, result, 1.5);
}

TEST(StereoCalibration, RecoversA190DegreeLensFromACharucoBoardSeenBeyond90Degrees) {
  const StereoRig rig = test::make_test_rig(640, 190.0, 0.12, 30.0, 0.0);
  const CalibrationTarget target({TargetSpec::Kind::kCharuco, 8, 6, 0.035, 0.026});
  sim::TargetPoseRange range;
  range.max_angle_rad = 88 * kDeg;
  range.min_distance_m = 0.22;
  range.max_distance_m = 0.45;
  range.max_tilt_rad = 40 * kDeg;
  const auto pairs = test::render_target_views(rig, target, 24, range, 11);
  const auto detected = detect_all(target, pairs);
  // Some corners were found more than 90° off the left camera's axis: the part of the lens a
  // pinhole-based fisheye model cannot represent.
  int beyond_90 = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    for (int id : detected.views[i].left.ids) {
      const Eigen::Vector3d p = pairs[i].T_left_from_target * target.corner_in_target(id);
      if (p.z() < 0.0) ++beyond_90;
    }
  }
  EXPECT_GT(beyond_90, 0);
  const StereoCalibration result =
      calibrate_stereo(target, detected.views, detected.left, detected.right);
  expect_recovers(rig, result, 2.0);
  // The rig file's camera maps the whole 190°.
  EXPECT_NEAR(KannalaBrandtCamera(result.left).max_incidence_angle(), 95 * kDeg, 1.0 * kDeg);
}

TEST(StereoCalibration, RejectsAViewThatFitsBadlyAndStillRecoversTheRig) {
  const auto& scene = checkerboard_scene();
  auto detected = scene.detected;
  // A mismatched pair: view 3's right image replaced by view 4's.
  detected.views[3].right = detected.views[4].right;
  const StereoCalibration result =
      calibrate_stereo(scene.target, detected.views, detected.left, detected.right);
  EXPECT_FALSE(result.views[3].left.used && result.views[3].right.used);
  const auto& rejected = result.views[3].left.used ? result.views[3].right : result.views[3].left;
  // Rejected whole, or all its corners dropped: either way the report says how badly it fit.
  EXPECT_NE(rejected.reason.find(" px"), std::string::npos) << rejected.reason;
  expect_recovers(scene.rig, result, 1.5);
}

TEST(StereoCalibration, TooFewViewsSaysHowManyAreNeeded) {
  const StereoRig rig = test::make_test_rig(480, 160.0, 0.10, 45.0, 0.0);
  const CalibrationTarget target({TargetSpec::Kind::kCheckerboard, 9, 6, 0.03});
  sim::TargetPoseRange range;
  range.max_angle_rad = 40 * kDeg;
  const auto detected = detect_all(target, test::render_target_views(rig, target, 3, range, 5));
  try {
    calibrate_stereo(target, detected.views, detected.left, detected.right);
    FAIL() << "three views calibrated";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("at least 6"), std::string::npos) << e.what();
  }
}

TEST(StereoCalibration, ImagesWithoutTheTargetAreReportedAsSuch) {
  const CalibrationTarget target({TargetSpec::Kind::kCheckerboard, 9, 6, 0.03});
  const cv::Mat blank(480, 480, CV_8UC1, cv::Scalar(128));
  std::vector<StereoView> views;
  for (int i = 0; i < 8; ++i) {
    views.push_back({"blank" + std::to_string(i), target.detect(blank), target.detect(blank)});
  }
  const CameraImageInfo info{480, 480, {239.5, 239.5}, 0.0};
  try {
    calibrate_stereo(target, views, info, info);
    FAIL() << "blank images calibrated";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("0 of 8 views"), std::string::npos) << e.what();
  }
}

TEST(StereoCalibration, TheRigFileHasTheCalibratedGeometryAndTheDeviceFrameAtTheMidpoint) {
  StereoCalibration c;
  c.left =
      dynamic_cast<const KannalaBrandtCamera&>(*test::make_test_rig(480, 180.0, 0.1, 0.0, 0.0).left)
          .params();
  c.right = c.left;
  c.T_left_from_right.translation() = Eigen::Vector3d(0.1, 0.0, 0.0);
  const StereoRig rig = rig_from_calibration(c, "mine", 45.0);
  EXPECT_NEAR(rig.baseline_m(), 0.1, 1e-12);
  EXPECT_TRUE(rig.T_device_from_left.translation().isApprox(Eigen::Vector3d(-0.05, 0, 0)));
  EXPECT_TRUE(rig.T_device_from_right.translation().isApprox(Eigen::Vector3d(0.05, 0, 0)));
  // Pitched 45° down: the optical axis points forward and down (device y is down).
  const Eigen::Vector3d axis = rig.T_device_from_left.linear().col(2);
  EXPECT_NEAR(axis.y(), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(axis.z(), std::sqrt(0.5), 1e-12);
}

TEST(ImageCircle, IsFoundFromTheBlackSurround) {
  const StereoRig rig = test::make_test_rig(480, 180.0, 0.1, 0.0, 0.0);
  const CalibrationTarget target({TargetSpec::Kind::kCheckerboard, 9, 6, 0.03});
  sim::TargetPoseRange range;
  const auto pairs = test::render_target_views(rig, target, 4, range, 3);
  std::vector<cv::Mat> frames;
  for (const auto& p : pairs)
    frames.push_back(p.left);
  const CameraImageInfo info = estimate_image_circle(frames);
  EXPECT_NEAR(info.circle_radius, rig.left->image_circle_radius(), 1.0);
  EXPECT_LT((info.circle_centre - rig.left->principal_point()).norm(), 1.0);
}

}  // namespace
}  // namespace ego3dpose::calib
