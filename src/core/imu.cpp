#include <cmath>
#include <stdexcept>

#include <ego3dpose/core/imu.hpp>

namespace ego3dpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// The rotation vector (axis × angle) taking a to b, both in the same frame.
Eigen::Vector3d rotation_vector(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::AngleAxisd delta(a.conjugate() * b);
  double angle = delta.angle();
  if (angle > kPi) angle -= 2.0 * kPi;  // the short way round
  return delta.axis() * angle;
}

}  // namespace

ImuSample ideal_imu_sample(const Trajectory& trajectory, int64_t t_ns, int64_t step_ns) {
  const DevicePose before = trajectory(t_ns - step_ns);
  const DevicePose now = trajectory(t_ns);
  const DevicePose after = trajectory(t_ns + step_ns);
  const double h = static_cast<double>(step_ns) * 1e-9;
  ImuSample sample;
  sample.t_ns = t_ns;
  // Body rates: the device-frame rotation from the pose before to the pose after, over 2h.
  sample.gyro_rad_s =
      rotation_vector(before.R_world_from_device, after.R_world_from_device) / (2.0 * h);
  const Eigen::Vector3d a_world =
      (after.p_device_in_world - 2.0 * now.p_device_in_world + before.p_device_in_world) / (h * h);
  const Eigen::Vector3d g_world(0.0, 0.0, -kGravity);
  sample.accel_m_s2 = now.R_world_from_device.conjugate() * (a_world - g_world);
  return sample;
}

std::vector<ImuSample> ideal_imu_samples(const Trajectory& trajectory, int64_t t0_ns, int64_t t1_ns,
                                         double rate_hz) {
  if (!(rate_hz > 0.0)) throw std::invalid_argument("ideal_imu_samples: rate_hz must be > 0");
  std::vector<ImuSample> samples;
  const double period_ns = 1e9 / rate_hz;
  for (int64_t k = 0;; ++k) {
    const auto t = t0_ns + static_cast<int64_t>(std::llround(static_cast<double>(k) * period_ns));
    if (t > t1_ns) break;
    samples.push_back(ideal_imu_sample(trajectory, t));
  }
  return samples;
}

ImuSpec ImuSpec::bmi088() {
  ImuSpec s;
  s.gyro_noise_density = 0.014 * kDeg;
  s.gyro_bias_initial = 1.0 * kDeg / 3.0;  // ±1 °/s read as 3 σ
  s.gyro_bias_random_walk = 1e-4;
  s.accel_noise_density = 175e-6 * kGravity;
  s.accel_bias_initial = 20e-3 * kGravity / 3.0;
  s.accel_bias_random_walk = 4e-4;
  s.scale_error = 0.01 / 3.0;
  s.misalignment_rad = 0.01 / 3.0;
  return s;
}

ImuErrors::ImuErrors(const ImuSpec& spec, uint64_t seed) : spec_(spec), rng_(seed) {
  gyro_bias_ = gaussian3() * spec_.gyro_bias_initial;
  accel_bias_ = gaussian3() * spec_.accel_bias_initial;
  const auto gain = [&] {
    Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        m(r, c) += (r == c ? spec_.scale_error : spec_.misalignment_rad) * normal_(rng_);
      }
    }
    return m;
  };
  gyro_gain_ = gain();
  accel_gain_ = gain();
}

Eigen::Vector3d ImuErrors::gaussian3() {
  const double x = normal_(rng_), y = normal_(rng_), z = normal_(rng_);
  return {x, y, z};
}

ImuSample ImuErrors::apply(const ImuSample& ideal, double dt_s) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("ImuErrors::apply: dt_s must be > 0");
  gyro_bias_ += gaussian3() * (spec_.gyro_bias_random_walk * std::sqrt(dt_s));
  accel_bias_ += gaussian3() * (spec_.accel_bias_random_walk * std::sqrt(dt_s));
  // White noise of density N (unit/√Hz) sampled at 1/dt: σ = N·√(1/dt).
  const double bandwidth = std::sqrt(1.0 / dt_s);
  ImuSample out = ideal;
  out.gyro_rad_s = gyro_gain_ * ideal.gyro_rad_s + gyro_bias_ +
                   gaussian3() * (spec_.gyro_noise_density * bandwidth);
  out.accel_m_s2 = accel_gain_ * ideal.accel_m_s2 + accel_bias_ +
                   gaussian3() * (spec_.accel_noise_density * bandwidth);
  return out;
}

}  // namespace ego3dpose
