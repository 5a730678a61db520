// The One Euro smoother: less jitter at rest, little lag when moving fast, restarts on gaps.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/one_euro.hpp>

namespace ego3dpose {
namespace {

constexpr int64_t kPeriodNs = 33'333'333;  // 30 Hz

PoseFrame at(int64_t t_ns, float x) {
  PoseFrame p;
  p.valid = true;
  p.times.capture_ns = t_ns;
  for (size_t j = 0; j < unrealego::kNumJoints; ++j)
    p.joints_m[3 * j] = x;
  return p;
}

// RMS frame-to-frame change of joint 0's x.
double jitter(const std::vector<double>& xs) {
  double sum = 0;
  for (size_t i = 1; i < xs.size(); ++i)
    sum += std::pow(xs[i] - xs[i - 1], 2);
  return std::sqrt(sum / static_cast<double>(xs.size() - 1));
}

SmoothingConfig enabled() {
  SmoothingConfig c;
  c.enabled = true;
  return c;
}

TEST(OneEuro, RemovesMostJitterFromAJointAtRest) {
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.01);  // 1 cm of estimation noise
  PoseSmoother smoother(enabled());
  std::vector<double> raw, smooth;
  for (int i = 0; i < 300; ++i) {
    PoseFrame p = at(i * kPeriodNs, static_cast<float>(0.3 + noise(rng)));
    raw.push_back(static_cast<double>(p.joints_m[0]));
    smoother.apply(p);
    smooth.push_back(static_cast<double>(p.joints_m[0]));
  }
  EXPECT_LT(jitter(smooth), 0.35 * jitter(raw));
}

// Lag behind a 1 m/s ramp once settled, seconds.
double ramp_lag_s(double beta) {
  SmoothingConfig c = enabled();
  c.beta = beta;
  PoseSmoother smoother(c);
  double lag = 0;
  for (int i = 0; i < 90; ++i) {
    const double t = i * kPeriodNs * 1e-9;
    PoseFrame p = at(i * kPeriodNs, static_cast<float>(t));
    smoother.apply(p);
    lag = t - static_cast<double>(p.joints_m[0]);
  }
  return lag;
}

TEST(OneEuro, FastMovesLagLessThanAFixedLowPassWould) {
  const double fixed = ramp_lag_s(0.0);
  const double adaptive = ramp_lag_s(SmoothingConfig{}.beta);
  // A first-order low-pass trails a ramp by about 1/(2π f_c) (plus a sampling term).
  EXPECT_NEAR(fixed, 1.0 / (2 * M_PI * 1.5), 0.035);
  EXPECT_LT(adaptive, 0.85 * fixed);
}

TEST(OneEuro, GapsInvalidPosesAndTimeGoingBackRestartTheFilter) {
  PoseSmoother smoother(enabled());
  PoseFrame p = at(0, 0.0f);
  smoother.apply(p);
  p = at(kPeriodNs, 1.0f);
  smoother.apply(p);
  EXPECT_LT(p.joints_m[0], 0.5f) << "smoothed";
  p = at(2 * kPeriodNs + 600'000'000, 2.0f);  // a 0.6 s gap
  smoother.apply(p);
  EXPECT_EQ(p.joints_m[0], 2.0f) << "a gap restarts from the new pose";
  PoseFrame lost = at(3 * kPeriodNs + 600'000'000, 9.0f);
  lost.valid = false;
  smoother.apply(lost);
  EXPECT_EQ(lost.joints_m[0], 9.0f) << "invalid poses pass unchanged";
  p = at(4 * kPeriodNs + 600'000'000, 3.0f);
  smoother.apply(p);
  EXPECT_EQ(p.joints_m[0], 3.0f) << "and restart the filter";
  p = at(kPeriodNs, 4.0f);  // time went back
  smoother.apply(p);
  EXPECT_EQ(p.joints_m[0], 4.0f);
}

TEST(OneEuro, ConfigErrorsNameTheKey) {
  auto reader = ConfigReader::from_string("smoothing: {min_cutoff_hz: 0}\n", "test.yaml");
  SmoothingConfig c;
  auto section = reader.child("smoothing");
  EXPECT_THROW(
      {
        try {
          c.load(section);
        } catch (const ConfigError& e) {
          EXPECT_NE(std::string(e.what()).find("smoothing.min_cutoff_hz"), std::string::npos);
          throw;
        }
      },
      ConfigError);
}

}  // namespace
}  // namespace ego3dpose
