// Calibration targets: every detected corner carries the id whose 3D position it shows, whichever
// way the board is turned (the detectors number the grid from any corner), ChArUco corners are
// found on a board the image cuts, and impossible boards are refused with the reason.
#include <cmath>

#include <gtest/gtest.h>

#include <ego3dpose/calib/target.hpp>

#include "support/calibration_views.hpp"

namespace ego3dpose::calib {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Renders the target at a pose and checks every detected corner against its id's projection.
void expect_ids_match_positions(const CalibrationTarget& target, const Eigen::Isometry3d& pose,
                                size_t min_corners) {
  const StereoRig rig = test::make_test_rig(640, 160.0, 0.1, 0.0, 0.0);
  const sim::PlanarTarget planar =
      sim::printed_target(target.draw(48, 1), target.spec().square_m, 48, 1);
  const cv::Mat image = sim::render_planar_target(*rig.left, pose, planar);
  const TargetObservation found = target.detect(image);
  ASSERT_GE(found.size(), min_corners);
  for (size_t i = 0; i < found.size(); ++i) {
    const Eigen::Vector2d truth =
        rig.left->project(pose * target.corner_in_target(found.ids[i])).pixel;
    EXPECT_LT((found.pixels[i] - truth).norm(), 0.3) << "corner id " << found.ids[i];
  }
}

Eigen::Isometry3d facing_pose(const CalibrationTarget& target, double distance, double roll_deg,
                              const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
               Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d centre(0.5 * target.width_m(), 0.5 * target.height_m(), 0.0);
  T.translation() = Eigen::Vector3d(0, 0, distance) + offset - T.linear() * centre;
  return T;
}

TEST(CalibrationTarget, CheckerboardCornersKeepTheirIdsWhicheverWayTheBoardIsTurned) {
  const CalibrationTarget target({TargetSpec::Kind::kCheckerboard, 9, 6, 0.03});
  for (double roll : {0.0, 90.0, 180.0, 270.0, 35.0}) {
    SCOPED_TRACE(roll);
    expect_ids_match_positions(target, facing_pose(target, 0.35, roll),
                               static_cast<size_t>(target.corner_count()));
  }
}

TEST(CalibrationTarget, CharucoCornersAreFoundOnABoardThatLeavesTheImage) {
  const CalibrationTarget target({TargetSpec::Kind::kCharuco, 8, 6, 0.035, 0.026});
  for (double roll : {0.0, 180.0}) {
    SCOPED_TRACE(roll);
    expect_ids_match_positions(target, facing_pose(target, 0.3, roll), 30);
  }
  // The board's centre 80° off the axis of a 160° lens: about half of it beyond the image.
  const Eigen::Vector3d centre = 0.3 * Eigen::Vector3d(std::sin(80 * kDeg), 0, std::cos(80 * kDeg));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), centre.normalized())
                   .toRotationMatrix();
  T.translation() =
      centre - T.linear() * Eigen::Vector3d(0.5 * target.width_m(), 0.5 * target.height_m(), 0);
  expect_ids_match_positions(target, T, 6);
}

TEST(CalibrationTarget, DrawsTheTopLeftSquareBlackInsideAWhiteMargin) {
  const CalibrationTarget target({TargetSpec::Kind::kCheckerboard, 9, 6, 0.03});
  const cv::Mat image = target.draw(20, 1);
  EXPECT_EQ(image.cols, 11 * 20);
  EXPECT_EQ(image.rows, 8 * 20);
  EXPECT_EQ(image.at<uint8_t>(5, 5), 255);    // margin
  EXPECT_EQ(image.at<uint8_t>(30, 30), 0);    // square (0, 0)
  EXPECT_EQ(image.at<uint8_t>(30, 50), 255);  // square (0, 1)
  EXPECT_TRUE(target.corner_in_target(8).isApprox(Eigen::Vector3d(0.03, 0.06, 0.0)));
}

TEST(CalibrationTarget, RefusesBoardsThatCannotWork) {
  auto message = [](const TargetSpec& spec) {
    try {
      CalibrationTarget target(spec);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({TargetSpec::Kind::kCheckerboard, 7, 7, 0.03}).find("ambiguous"),
            std::string::npos);
  EXPECT_NE(message({TargetSpec::Kind::kCheckerboard, 2, 7, 0.03}).find("3 to 64"),
            std::string::npos);
  EXPECT_NE(message({TargetSpec::Kind::kCharuco, 8, 6, 0.03, 0.04}).find("smaller"),
            std::string::npos);
  TargetSpec unknown{TargetSpec::Kind::kCharuco, 8, 6, 0.03, 0.02, "DICT_9X9"};
  EXPECT_NE(message(unknown).find("DICT_9X9"), std::string::npos);
  TargetSpec small{TargetSpec::Kind::kCharuco, 20, 12, 0.03, 0.02, "DICT_4X4_50"};
  EXPECT_NE(message(small).find("needs 120 markers"), std::string::npos);
  EXPECT_THROW(parse_target_kind("circles"), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::calib
