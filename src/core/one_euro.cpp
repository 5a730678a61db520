#include <cmath>

#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/one_euro.hpp>

namespace ego3dpose {

namespace {

// Exponential smoothing factor of a first-order low-pass with this cutoff, for a step dt.
double alpha(double cutoff_hz, double dt_s) {
  const double tau = 1.0 / (2.0 * M_PI * cutoff_hz);
  return 1.0 / (1.0 + tau / dt_s);
}

}  // namespace

void SmoothingConfig::load(ConfigReader& reader) {
  reader.get("enabled", enabled);
  reader.get("min_cutoff_hz", min_cutoff_hz);
  reader.check(min_cutoff_hz > 0 && std::isfinite(min_cutoff_hz), "min_cutoff_hz",
               "must be a positive frequency");
  reader.get("beta", beta);
  reader.check(beta >= 0 && std::isfinite(beta), "beta", "must not be negative");
  reader.get("d_cutoff_hz", d_cutoff_hz);
  reader.check(d_cutoff_hz > 0 && std::isfinite(d_cutoff_hz), "d_cutoff_hz",
               "must be a positive frequency");
  reader.get("reset_after_s", reset_after_s);
  reader.check(reset_after_s > 0, "reset_after_s", "must be positive");
}

YAML::Node SmoothingConfig::to_yaml() const {
  YAML::Node node;
  node["enabled"] = enabled;
  node["min_cutoff_hz"] = min_cutoff_hz;
  node["beta"] = beta;
  node["d_cutoff_hz"] = d_cutoff_hz;
  node["reset_after_s"] = reset_after_s;
  return node;
}

void PoseSmoother::apply(PoseFrame& pose) {
  if (!pose.valid) {
    primed_ = false;
    return;
  }
  const double dt = 1e-9 * static_cast<double>(pose.times.capture_ns - last_ns_);
  if (!primed_ || dt <= 0.0 || dt > config_.reset_after_s) {
    position_ = pose.joints_m;
    speed_.fill(0.0);
    last_ns_ = pose.times.capture_ns;
    primed_ = true;
    return;
  }
  last_ns_ = pose.times.capture_ns;
  const double a_speed = alpha(config_.d_cutoff_hz, dt);
  for (size_t j = 0; j < speed_.size(); ++j) {
    float* x = &pose.joints_m[3 * j];
    float* prev = &position_[3 * j];
    double step2 = 0.0;
    for (int k = 0; k < 3; ++k)
      step2 += std::pow(static_cast<double>(x[k] - prev[k]), 2);
    const double dx = std::sqrt(step2) / dt;
    speed_[j] += a_speed * (dx - speed_[j]);
    const double a = alpha(config_.min_cutoff_hz + config_.beta * speed_[j], dt);
    for (int k = 0; k < 3; ++k) {
      prev[k] += static_cast<float>(a * static_cast<double>(x[k] - prev[k]));
      x[k] = prev[k];
    }
  }
}

}  // namespace ego3dpose
