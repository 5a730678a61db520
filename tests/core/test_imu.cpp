// What an ideal head-mounted IMU reads along a trajectory, and the MEMS error model's statistics
// against the figures it is given.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/core/imu.hpp>

#include "support/head_motion.hpp"

namespace ego3dpose {
namespace {

using test::kDeg;
using test::kPi;

TEST(Imu, AtRestTheAccelerometerReadsOneGUpAndTheGyroscopeNothing) {
  const ImuSample level = ideal_imu_sample(test::still(0.0), 1'000'000'000);
  EXPECT_NEAR((level.accel_m_s2 - Eigen::Vector3d(0, 0, kGravity)).norm(), 0.0, 1e-6);
  EXPECT_NEAR(level.gyro_rad_s.norm(), 0.0, 1e-9);
  // Pitched 90°: "up" (the world's z in the device frame) is along the device's x axis.
  const Trajectory pitched = test::still(90 * kDeg);
  const ImuSample tilted = ideal_imu_sample(pitched, 1'000'000'000);
  const Eigen::Vector3d up_in_device =
      pitched(0).R_world_from_device.conjugate() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((tilted.accel_m_s2 - kGravity * up_in_device).norm(), 0.0, 1e-6);
  EXPECT_NEAR(std::abs(up_in_device.x()), 1.0, 1e-9);
}

TEST(Imu, AConstantTurnReadsItsRateInTheDeviceFrame) {
  const Eigen::Quaterniond mount = test::yaw_pitch_roll(0.2, -0.6, 0.4);
  const double rate = 3.0;  // rad/s about the world's up
  const Trajectory turning = [&](int64_t t_ns) {
    DevicePose pose;
    pose.R_world_from_device =
        Eigen::Quaterniond(
            Eigen::AngleAxisd(rate * static_cast<double>(t_ns) * 1e-9, Eigen::Vector3d::UnitZ())) *
        mount;
    return pose;
  };
  const ImuSample s = ideal_imu_sample(turning, 2'000'000'000);
  const Eigen::Vector3d expected = mount.conjugate() * Eigen::Vector3d(0, 0, rate);
  EXPECT_NEAR((s.gyro_rad_s - expected).norm(), 0.0, 1e-6);
}

TEST(Imu, CircularMotionReadsTheCentripetalAcceleration) {
  const double r = 0.5, w = 4.0;
  const Trajectory circle = [&](int64_t t_ns) {
    const double t = static_cast<double>(t_ns) * 1e-9;
    DevicePose pose;
    pose.p_device_in_world = {r * std::cos(w * t), r * std::sin(w * t), 1.0};
    return pose;
  };
  const int64_t t_ns = 700'000'000;
  const double t = 0.7;
  const ImuSample s = ideal_imu_sample(circle, t_ns);
  const Eigen::Vector3d expected(-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t),
                                 kGravity);
  EXPECT_NEAR((s.accel_m_s2 - expected).norm(), 0.0, 1e-4);
  const std::vector<ImuSample> samples = ideal_imu_samples(circle, 0, 1'000'000'000, 200.0);
  ASSERT_EQ(samples.size(), 201u);
  EXPECT_EQ(samples[1].t_ns, 5'000'000);
  EXPECT_EQ(samples.back().t_ns, 1'000'000'000);
}

TEST(Imu, ASplineThroughThirtyPosesASecondGivesTheImuBetweenThem) {
  // Fast head turns sampled as synth's frames are, 30 a second: the IMU read along the spline
  // through them at 200 Hz is close to the one along the true motion.
  const Trajectory truth = test::fast_head_turns();
  std::vector<int64_t> times;
  std::vector<DevicePose> poses;
  for (int64_t t = 0; t <= 10'000'000'000; t += 33'333'333) {
    times.push_back(t);
    poses.push_back(truth(t));
  }
  const Trajectory spline = spline_trajectory(times, poses);
  double gyro_sq = 0, accel_sq = 0, rate_sq = 0;
  int n = 0;
  for (int64_t t = 1'000'000'000; t < 9'000'000'000; t += 5'000'000) {
    const ImuSample a = ideal_imu_sample(truth, t), b = ideal_imu_sample(spline, t);
    gyro_sq += (a.gyro_rad_s - b.gyro_rad_s).squaredNorm();
    accel_sq += (a.accel_m_s2 - b.accel_m_s2).squaredNorm();
    rate_sq += a.gyro_rad_s.squaredNorm();
    ++n;
  }
  const double gyro_rms_deg = std::sqrt(gyro_sq / n) / kDeg;
  const double rate_rms_deg = std::sqrt(rate_sq / n) / kDeg;
  EXPECT_LT(gyro_rms_deg, 0.02 * rate_rms_deg)
      << gyro_rms_deg << " of " << rate_rms_deg << " deg/s";
  EXPECT_LT(std::sqrt(accel_sq / n), 0.1) << "m/s^2";
  // The poses themselves are passed through.
  const DevicePose at = spline(times[40]);
  EXPECT_NEAR((at.p_device_in_world - poses[40].p_device_in_world).norm(), 0.0, 1e-9);
  EXPECT_NEAR(at.R_world_from_device.angularDistance(poses[40].R_world_from_device), 0.0, 1e-9);
  // At the first pose the IMU is as smooth as inside (no jump to a held end pose).
  EXPECT_LT((ideal_imu_sample(spline, 0).accel_m_s2 - ideal_imu_sample(truth, 0).accel_m_s2).norm(),
            1.0);
  EXPECT_THROW(spline_trajectory({0}, {DevicePose{}}), std::invalid_argument);
  EXPECT_THROW(spline_trajectory({5, 5}, {DevicePose{}, DevicePose{}}), std::invalid_argument);
}

TEST(Imu, TheErrorModelHasTheNoiseDensityAndBiasWalkItIsGiven) {
  constexpr double kRate = 200.0;
  ImuSpec noise_only;
  noise_only.gyro_noise_density = 0.014 * kDeg;
  noise_only.accel_noise_density = 175e-6 * kGravity;
  ImuErrors unit(noise_only, 11);
  const ImuSample ideal = ideal_imu_sample(test::still(0.0), 0);
  double gyro_sq = 0, accel_sq = 0;
  constexpr int kSamples = 20000;
  for (int i = 0; i < kSamples; ++i) {
    const ImuSample s = unit.apply(ideal, 1.0 / kRate);
    gyro_sq += (s.gyro_rad_s - ideal.gyro_rad_s).squaredNorm();
    accel_sq += (s.accel_m_s2 - ideal.accel_m_s2).squaredNorm();
  }
  // σ per axis = density × √rate.
  EXPECT_NEAR(std::sqrt(gyro_sq / (3.0 * kSamples)),
              noise_only.gyro_noise_density * std::sqrt(kRate),
              0.03 * noise_only.gyro_noise_density * std::sqrt(kRate));
  EXPECT_NEAR(std::sqrt(accel_sq / (3.0 * kSamples)),
              noise_only.accel_noise_density * std::sqrt(kRate),
              0.03 * noise_only.accel_noise_density * std::sqrt(kRate));

  // The bias walks as σ = walk × √t, over many units.
  ImuSpec walk_only;
  walk_only.gyro_bias_random_walk = 1e-4;
  double bias_sq = 0;
  constexpr int kUnits = 300;
  constexpr double kSeconds = 50.0;
  for (int u = 0; u < kUnits; ++u) {
    ImuErrors walker(walk_only, 1000 + static_cast<uint64_t>(u));
    for (int i = 0; i < static_cast<int>(kSeconds * 20); ++i)
      walker.apply(ideal, 0.05);
    bias_sq += walker.gyro_bias().squaredNorm();
  }
  const double expected = walk_only.gyro_bias_random_walk * std::sqrt(kSeconds);
  EXPECT_NEAR(std::sqrt(bias_sq / (3.0 * kUnits)), expected, 0.1 * expected);

  // A unit's turn-on bias, scale and misalignment are its own and stay fixed.
  ImuErrors a(ImuSpec::bmi088(), 1), b(ImuSpec::bmi088(), 2);
  EXPECT_GT((a.gyro_bias() - b.gyro_bias()).norm(), 0.0);
  EXPECT_LT(a.gyro_bias().norm(), 5 * ImuSpec::bmi088().gyro_bias_initial * std::sqrt(3.0));
}

}  // namespace
}  // namespace ego3dpose
