#include <algorithm>
#include <array>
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

// The second derivatives of a natural cubic spline through (t[i], y[i]) (tridiagonal solve).
std::vector<double> natural_spline_moments(const std::vector<double>& t,
                                           const std::vector<double>& y) {
  const size_t n = t.size();
  std::vector<double> m(n, 0.0), c(n, 0.0), d(n, 0.0);
  for (size_t i = 1; i + 1 < n; ++i) {
    const double h0 = t[i] - t[i - 1], h1 = t[i + 1] - t[i];
    const double a = h0 / 6.0, b = (h0 + h1) / 3.0, cc = h1 / 6.0;
    const double r = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
    const double denom = b - a * c[i - 1];
    c[i] = cc / denom;
    d[i] = (r - a * d[i - 1]) / denom;
  }
  for (size_t i = n - 1; i-- > 1;)
    m[i] = d[i] - c[i] * m[i + 1];
  return m;
}

struct Spline {
  std::vector<double> t, y, m;
  double at(size_t k, double x) const {  // on the segment [t[k], t[k+1]]
    const double h = t[k + 1] - t[k];
    const double a = (t[k + 1] - x) / h, b = (x - t[k]) / h;
    return a * y[k] + b * y[k + 1] +
           ((a * a * a - a) * m[k] + (b * b * b - b) * m[k + 1]) * h * h / 6.0;
  }
};

}  // namespace

Trajectory spline_trajectory(const std::vector<int64_t>& times_ns,
                             const std::vector<DevicePose>& poses) {
  if (times_ns.size() < 2 || times_ns.size() != poses.size()) {
    throw std::invalid_argument("spline_trajectory: need at least 2 poses, one per time");
  }
  std::vector<double> t(times_ns.size());
  for (size_t i = 0; i < t.size(); ++i) {
    if (i > 0 && times_ns[i] <= times_ns[i - 1])
      throw std::invalid_argument("spline_trajectory: times must increase");
    t[i] = static_cast<double>(times_ns[i] - times_ns[0]) * 1e-9;
  }
  std::array<Spline, 7> splines;  // x, y, z, qw, qx, qy, qz
  Eigen::Quaterniond previous = poses.front().R_world_from_device;
  for (auto& sp : splines)
    sp.t = t;
  for (const DevicePose& pose : poses) {
    Eigen::Quaterniond q = pose.R_world_from_device.normalized();
    if (q.coeffs().dot(previous.coeffs()) < 0) q.coeffs() *= -1.0;  // the nearer of ±q
    previous = q;
    const double values[7] = {pose.p_device_in_world.x(),
                              pose.p_device_in_world.y(),
                              pose.p_device_in_world.z(),
                              q.w(),
                              q.x(),
                              q.y(),
                              q.z()};
    for (size_t c = 0; c < 7; ++c)
      splines[c].y.push_back(values[c]);
  }
  for (auto& sp : splines)
    sp.m = natural_spline_moments(sp.t, sp.y);
  const int64_t t0 = times_ns.front();
  return [splines, t0](int64_t t_ns) {
    const std::vector<double>& knots = splines[0].t;
    // Past the ends the end segments' cubics go on (natural: no jump in acceleration), so a
    // difference taken at the first or last pose stays smooth.
    const double x = static_cast<double>(t_ns - t0) * 1e-9;
    const auto upper = std::upper_bound(knots.begin(), knots.end(), x);
    const size_t k =
        std::min(static_cast<size_t>(std::max<std::ptrdiff_t>(upper - knots.begin(), 1)) - 1,
                 knots.size() - 2);
    DevicePose pose;
    pose.p_device_in_world = {splines[0].at(k, x), splines[1].at(k, x), splines[2].at(k, x)};
    pose.R_world_from_device = Eigen::Quaterniond(splines[3].at(k, x), splines[4].at(k, x),
                                                  splines[5].at(k, x), splines[6].at(k, x))
                                   .normalized();
    return pose;
  };
}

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
