// Down in a camera's frame, the attitude filter's tilt error the lifter is trained with, and the
// standing height read from a pose's leg bones.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/core/gravity.hpp>

namespace ego3dpose {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(Gravity, DownInACameraFollowsItsOrientation) {
  // OpenCV axes (x right, y down, z forward) of a level camera looking along the world's x:
  // its y axis is the world's −z, so down is +y.
  Eigen::Matrix3d level;
  level.col(0) = -Eigen::Vector3d::UnitY();
  level.col(1) = -Eigen::Vector3d::UnitZ();
  level.col(2) = Eigen::Vector3d::UnitX();
  EXPECT_NEAR((down_in_camera(level) - Eigen::Vector3f::UnitY()).norm(), 0.0, 1e-6);
  // Pitched 60° down (about its own x axis), down moves towards its optical axis.
  const Eigen::Matrix3d pitched = level * Eigen::AngleAxisd(-60 * kDeg, Eigen::Vector3d::UnitX());
  const Eigen::Vector3f down = down_in_camera(pitched);
  EXPECT_NEAR(down.z(), std::sin(60 * kDeg), 1e-6);
  EXPECT_NEAR(down.y(), std::cos(60 * kDeg), 1e-6);
  EXPECT_NEAR(down.norm(), 1.0, 1e-6);
}

TEST(Gravity, TiltErrorHasTheRequestedRmsAndNoPreferredDirection) {
  const Eigen::Vector3f down = Eigen::Vector3f(0.2F, 0.9F, 0.4F).normalized();
  std::mt19937_64 rng(7);
  double sum_sq = 0.0;
  Eigen::Vector3d mean_offset = Eigen::Vector3d::Zero();
  constexpr int kDraws = 20000;
  for (int i = 0; i < kDraws; ++i) {
    const Eigen::Vector3f t = tilted_down(down, 2.0, rng);
    ASSERT_NEAR(t.norm(), 1.0, 1e-5);
    const double angle = std::acos(std::clamp(static_cast<double>(t.dot(down)), -1.0, 1.0));
    sum_sq += angle * angle;
    mean_offset += (t - down).cast<double>();
  }
  EXPECT_NEAR(std::sqrt(sum_sq / kDraws) / kDeg, 2.0, 0.05);
  // Unbiased sideways: the mean offset is far below the tilt itself (2° ≈ 0.035).
  EXPECT_LT(
      (mean_offset / kDraws - (mean_offset / kDraws).dot(down.cast<double>()) * down.cast<double>())
          .norm(),
      0.002);
  EXPECT_EQ(tilted_down(down, 0.0, rng), down);
}

// A standing pose of the simulator's proportions for a person `height_m` tall, pelvis-relative;
// `knee_bend` folds both shins back.
std::vector<float> legs_pose(double height_m, double knee_bend) {
  const double k = height_m / 1.75;
  std::vector<float> p(48, 0.0F);
  const auto set = [&](int j, const Eigen::Vector3d& v) {
    for (int c = 0; c < 3; ++c)
      p[static_cast<size_t>(3 * j + c)] = static_cast<float>(v[c]);
  };
  for (int side = 0; side < 2; ++side) {
    const double x = (side == 0 ? -0.1 : 0.1) * k;
    const Eigen::Vector3d hip(x, 0.05 * k, 0.0), knee = hip + Eigen::Vector3d(0, 0.41 * k, 0);
    const Eigen::Vector3d shin(0.0, std::cos(knee_bend), -std::sin(knee_bend));
    set(8 + side, hip);
    set(10 + side, knee);
    set(12 + side, knee + 0.40 * k * shin);
  }
  set(1, Eigen::Vector3d(0, -0.5 * k, 0));  // neck and head: not read
  set(0, Eigen::Vector3d(0, -0.6 * k, 0));
  return p;
}

TEST(Gravity, StatureComesFromTheLegBonesWhateverThePose) {
  EXPECT_NEAR(stature_from_pose(legs_pose(1.75, 0.0)), 1.75, 1e-5);
  EXPECT_NEAR(stature_from_pose(legs_pose(1.62, 0.0)), 1.62, 1e-5);
  // Kneeling or sitting (knees bent 90°) is the same person.
  EXPECT_NEAR(stature_from_pose(legs_pose(1.62, 90 * kDeg)), 1.62, 1e-5);
  EXPECT_THROW(stature_from_pose(std::vector<float>(18 * 3)), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
