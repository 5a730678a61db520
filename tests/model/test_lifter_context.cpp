// What the lifter reads of a frame besides its keypoints: the row layout a trained model depends
// on, the flags that say what is unknown, and the IMU-like and stated-height-like errors drawn from
// a frame's truth.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/model/lifter_context.hpp>

namespace ego3dpose::model {
namespace {

LifterConfig reading(bool gravity, bool height) {
  LifterConfig c;
  c.enabled = true;
  c.gravity_input = gravity;
  c.height_input = height;
  return c;
}

TEST(LifterContext, RowsHoldDownThenHeightEachWithAKnownFlag) {
  const LifterConfig both = reading(true, true);
  EXPECT_EQ(lifter_context_features(both), 6);
  LifterContext c;
  c.down_left = Eigen::Vector3f(0.0F, 0.6F, 0.8F);
  c.height_m = 1.85F;
  const std::vector<float> row = lifter_context_row(both, c);
  ASSERT_EQ(row.size(), 6U);
  EXPECT_FLOAT_EQ(row[1], 0.6F);
  EXPECT_FLOAT_EQ(row[2], 0.8F);
  EXPECT_FLOAT_EQ(row[3], 1.0F);
  EXPECT_NEAR(row[4], 1.0F, 1e-5);  // 10 cm over the mean height
  EXPECT_FLOAT_EQ(row[5], 1.0F);
  // Unknown: zeros, flags down.
  EXPECT_EQ(lifter_context_row(both, {}), std::vector<float>(6, 0.0F));
  // Only what the model reads.
  EXPECT_EQ(lifter_context_row(reading(true, false), c).size(), 4U);
  EXPECT_EQ(lifter_context_row(reading(false, true), c), (std::vector<float>{row[4], 1.0F}));
  EXPECT_TRUE(lifter_context_row(reading(false, false), c).empty());
}

TEST(LifterContext, ACallersBadValueIsRefused) {
  LifterContext c;
  c.down_left = Eigen::Vector3f(0.0F, 2.0F, 0.0F);
  EXPECT_THROW((void)lifter_context_row(reading(true, false), c), std::invalid_argument);
  c.down_left = Eigen::Vector3f(0.0F, std::nanf(""), 0.0F);
  EXPECT_THROW((void)lifter_context_row(reading(true, false), c), std::invalid_argument);
  LifterContext h;
  h.height_m = 17.5F;  // centimetres by mistake... of a giant
  EXPECT_THROW((void)lifter_context_row(reading(false, true), h), std::invalid_argument);
}

TEST(LifterContext, FromTheTruthTiltsDownAndBlursTheHeightAsAsked) {
  // A pose of a 1.75 m person in the simulator's proportions: legs straight down (y).
  std::vector<float> pose(48, 0.0F);
  for (int side = 0; side < 2; ++side) {
    const float x = side == 0 ? -0.1F : 0.1F;
    const float ys[3] = {0.05F, 0.46F, 0.86F};  // hip, knee, ankle
    for (int k = 0; k < 3; ++k) {
      pose[static_cast<size_t>(3 * (8 + 2 * k + side))] = x;
      pose[static_cast<size_t>(3 * (8 + 2 * k + side) + 1)] = ys[k];
    }
  }
  const std::vector<float> down = {0.0F, 0.8F, 0.6F};
  LifterContextOptions options;
  options.gravity = options.height = true;
  options.tilt_error_deg = 2.0;
  options.height_error_m = 0.04;
  std::mt19937_64 rng(3);
  double tilt_sq = 0.0, height_sum = 0.0, height_sq = 0.0;
  constexpr int kDraws = 4000;
  for (int i = 0; i < kDraws; ++i) {
    const LifterContext c = lifter_context_from_truth(down, pose, options, rng);
    ASSERT_TRUE(c.down_left && c.height_m);
    const auto height = static_cast<double>(*c.height_m);
    const double cos_tilt = c.down_left->dot(Eigen::Vector3f(down[0], down[1], down[2]));
    tilt_sq += std::pow(std::acos(std::min(1.0, cos_tilt)) * 180.0 / M_PI, 2);
    height_sum += height;
    height_sq += std::pow(height - 1.75, 2);
  }
  EXPECT_NEAR(std::sqrt(tilt_sq / kDraws), 2.0, 0.1);
  EXPECT_NEAR(height_sum / kDraws, 1.75, 0.004);
  EXPECT_NEAR(std::sqrt(height_sq / kDraws), 0.04, 0.003);
  // Not asked for, or not in the truth: unknown.
  options.height = false;
  EXPECT_FALSE(lifter_context_from_truth(down, pose, options, rng).height_m);
  EXPECT_FALSE(lifter_context_from_truth({}, pose, options, rng).down_left);
}

}  // namespace
}  // namespace ego3dpose::model
