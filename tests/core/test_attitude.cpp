// The gravity and attitude filter against the synthetic truth: a stationary start with a biased
// gyroscope, fast head turns while walking with a BMI088's errors, a gap in the samples, and
// samples that must be ignored.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/core/attitude.hpp>

#include "support/head_motion.hpp"

namespace ego3dpose {
namespace {

using test::angle_deg;
using test::kDeg;

constexpr double kRate = 200.0;
constexpr int64_t kPeriodNs = 5'000'000;

Eigen::Vector3d true_down(const Trajectory& trajectory, int64_t t_ns) {
  return trajectory(t_ns).R_world_from_device.conjugate() * -Eigen::Vector3d::UnitZ();
}

struct Errors {
  double rms_deg = 0, max_deg = 0;
};

// Runs the filter over [0, seconds) of `trajectory` as `unit` reports it; the gravity error over
// samples at or after `from_s`, skipping [skip_from_s, skip_to_s) (no samples there).
Errors run(AttitudeFilter& filter, const Trajectory& trajectory, ImuErrors& unit, double seconds,
           double from_s, double skip_from_s = -1, double skip_to_s = -1) {
  double sum_sq = 0;
  int n = 0;
  Errors e;
  for (int64_t t = 0; t < static_cast<int64_t>(seconds * 1e9); t += kPeriodNs) {
    const double ts = static_cast<double>(t) * 1e-9;
    if (ts >= skip_from_s && ts < skip_to_s) continue;
    filter.update(unit.apply(ideal_imu_sample(trajectory, t), 1.0 / kRate));
    if (ts < from_s || !filter.ready()) continue;
    const double err = angle_deg(filter.down_in_device(), true_down(trajectory, t));
    sum_sq += err * err;
    e.max_deg = std::max(e.max_deg, err);
    ++n;
  }
  e.rms_deg = n > 0 ? std::sqrt(sum_sq / n) : 0;
  return e;
}

TEST(AttitudeFilter, LevelsFromAStationaryStartAndLearnsTheTiltAxesGyroBias) {
  const Trajectory still = test::still(40 * kDeg);
  ImuSpec spec = ImuSpec::bmi088();
  spec.gyro_bias_initial = 1.0 * kDeg;  // a large turn-on bias: 1 °/s, 1 σ
  ImuErrors unit(spec, 5);
  AttitudeFilter filter;
  const Errors first = run(filter, still, unit, 0.5, 0.25);
  EXPECT_LT(first.max_deg, 1.0) << "levelled from the first samples";
  const Errors later = run(filter, still, unit, 60.0, 30.0);
  // The floor is the accelerometer's own turn-on bias and misalignment (about 0.4° for these
  // figures): no filter levels better than its accelerometer.
  EXPECT_LT(later.max_deg, 1.0);
  // Only the bias about the two axes perpendicular to gravity is observable without a compass.
  const Eigen::Vector3d down = true_down(still, 0);
  const auto tilt_part = [&](const Eigen::Vector3d& v) { return v - down * down.dot(v); };
  EXPECT_LT((tilt_part(filter.gyro_bias()) - tilt_part(unit.gyro_bias())).norm(), 0.05 * kDeg)
      << "true " << unit.gyro_bias().transpose() << " estimated " << filter.gyro_bias().transpose();
}

TEST(AttitudeFilter, GravityStaysWithinAFewDegreesThroughFastHeadTurnsWhileWalking) {
  const Trajectory head = test::fast_head_turns();
  ImuErrors unit(ImuSpec::bmi088(), 17);
  AttitudeFilter filter;
  const Errors e = run(filter, head, unit, 30.0, 2.0);
  RecordProperty("gravity_rms_deg_x1000", static_cast<int>(e.rms_deg * 1000));
  EXPECT_LT(e.rms_deg, 2.0);
  EXPECT_LT(e.max_deg, 5.0);
  // The rates are the gyroscope's, less the bias: close to the truth.
  const ImuSample truth = ideal_imu_sample(head, 29'995'000'000);
  EXPECT_LT((filter.rate_rad_s() - truth.gyro_rad_s).norm(), 3 * kDeg);
}

TEST(AttitudeFilter, AGapReLevelsAndBadSamplesAreIgnored) {
  const Trajectory head = test::fast_head_turns();
  ImuErrors unit(ImuSpec::bmi088(), 23);
  AttitudeFilter filter;
  run(filter, head, unit, 5.0, 5.0);
  const int64_t last = filter.last_t_ns();
  ImuSample nan = ideal_imu_sample(head, last + kPeriodNs);
  nan.gyro_rad_s.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(filter.update(nan), AttitudeFilter::Outcome::kRejected);
  ImuSample same_time = ideal_imu_sample(head, last);
  EXPECT_EQ(filter.update(same_time), AttitudeFilter::Outcome::kRejected);
  ImuSample backwards = ideal_imu_sample(head, last - 3 * kPeriodNs);
  EXPECT_EQ(filter.update(backwards), AttitudeFilter::Outcome::kRejected);
  EXPECT_EQ(filter.rejected(), 3u);
  EXPECT_LT(angle_deg(filter.down_in_device(), true_down(head, last)), 5.0)
      << "the ignored samples changed nothing";

  // 0.5 s without samples, then the filter goes on: within half a second it is back.
  AttitudeFilter gapped;
  const Errors after = run(gapped, head, unit, 12.0, 10.5, 9.5, 10.0);
  EXPECT_EQ(gapped.gaps(), 1u);
  EXPECT_LT(after.max_deg, 5.0);
}

}  // namespace
}  // namespace ego3dpose
