#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/sim/camera_effects.hpp>

namespace ego3dpose::sim {

double TakeCameraEffects::gain_at(double t_s) const {
  return 1.0 + drift_amplitude * std::sin(2.0 * M_PI * t_s / drift_period_s + drift_phase);
}

TakeCameraEffects draw_take_effects(const CameraEffectsOptions& options, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TakeCameraEffects take;
  const double lo = std::log(std::max(options.exposure_min_s, 1e-6));
  const double hi = std::log(std::max(options.exposure_max_s, options.exposure_min_s));
  take.exposure_s = std::exp(lo + (hi - lo) * u(rng));
  // Longer exposures are dimmer scenes: more gain, so more noise of both kinds.
  const double dimness = hi > lo ? (std::log(take.exposure_s) - lo) / (hi - lo) : 0.5;
  take.read_noise = options.read_noise_max * (0.3 + 0.7 * dimness) * u(rng);
  take.shot_noise = options.shot_noise_max * (0.3 + 0.7 * dimness) * u(rng);
  take.drift_amplitude = options.exposure_drift * u(rng);
  take.drift_period_s = 1.0 + 3.0 * u(rng);
  take.drift_phase = 2.0 * M_PI * u(rng);
  return take;
}

RotationBlur::RotationBlur(const CameraModel& camera)
    : width_(camera.width()), height_(camera.height()) {
  flow_.assign(static_cast<size_t>(width_) * static_cast<size_t>(height_),
               Eigen::Matrix<float, 2, 3>::Zero());
  const Eigen::Vector2d centre = camera.principal_point();
  const double circle = camera.image_circle_radius();
  constexpr double kStep = 1e-3;  // radians: small against the blur, large against rounding
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const Eigen::Vector2d pixel(x, y);
      if (circle > 0 && (pixel - centre).norm() > circle) continue;
      const Eigen::Vector3d ray = camera.unproject(pixel);
      if (!ray.allFinite() || ray.norm() < 0.5) continue;
      Eigen::Matrix<float, 2, 3> f;
      bool ok = true;
      for (int k = 0; k < 3 && ok; ++k) {
        // The camera turning by +θ about axis k moves a fixed direction by −θ in its frame.
        const Eigen::Vector3d turn = Eigen::Vector3d::Unit(k).cross(ray);
        const Projection ahead = camera.project(ray - kStep * turn);
        const Projection behind = camera.project(ray + kStep * turn);
        ok = ahead.valid && behind.valid;
        if (ok) f.col(k) = ((ahead.pixel - behind.pixel) / (2.0 * kStep)).cast<float>();
      }
      if (ok)
        flow_[static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)] = f;
    }
  }
}

Eigen::Vector2f RotationBlur::pixel_motion(int x, int y, const Eigen::Vector3d& angle_cam) const {
  return flow_[static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)] *
         angle_cam.cast<float>();
}

void RotationBlur::apply(cv::Mat& bgr, const Eigen::Vector3d& omega_cam, double exposure_s) const {
  CV_Assert(bgr.cols == width_ && bgr.rows == height_ && bgr.type() == CV_8UC3);
  const Eigen::Vector3f angle = (omega_cam * exposure_s).cast<float>();
  // Longest motion in the image, for the number of samples along it (about one per pixel).
  float longest = 0.0f;
  for (const auto& f : flow_)
    longest = std::max(longest, (f * angle).norm());
  if (longest < 0.25f) return;  // under a quarter pixel: nothing to see
  constexpr int kMaxTaps = 15;
  const int taps = std::min(kMaxTaps, 1 + static_cast<int>(std::ceil(longest)));
  cv::Mat sum = cv::Mat::zeros(bgr.size(), CV_32FC3);
  cv::Mat map_x(bgr.size(), CV_32FC1), map_y(bgr.size(), CV_32FC1), sample;
  for (int t = 0; t < taps; ++t) {
    // Sample times spread over the exposure, centred on the frame's instant.
    const float s = (static_cast<float>(t) + 0.5f) / static_cast<float>(taps) - 0.5f;
    for (int y = 0; y < height_; ++y) {
      auto* mx = map_x.ptr<float>(y);
      auto* my = map_y.ptr<float>(y);
      const Eigen::Matrix<float, 2, 3>* f = &flow_[static_cast<size_t>(y) * width_];
      for (int x = 0; x < width_; ++x) {
        const Eigen::Vector2f d = f[x] * angle;
        mx[x] = static_cast<float>(x) + s * d.x();
        my[x] = static_cast<float>(y) + s * d.y();
      }
    }
    cv::remap(bgr, sample, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::accumulate(sample, sum);
  }
  sum.convertTo(bgr, CV_8UC3, 1.0 / taps);
}

void add_sensor_noise(cv::Mat& bgr, double read_noise, double shot_noise, uint64_t seed) {
  if (read_noise <= 0.0 && shot_noise <= 0.0) return;
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3);
  cv::Mat sigma;
  // σ = sqrt(read² + shot · I): per pixel and channel.
  cv::multiply(f, cv::Scalar::all(std::max(shot_noise, 0.0)), sigma);
  cv::add(sigma, cv::Scalar::all(read_noise * read_noise), sigma);
  cv::sqrt(sigma, sigma);
  cv::Mat n(f.size(), CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(n, cv::RNG::NORMAL, 0.0, 1.0);
  f += n.mul(sigma);
  f.convertTo(bgr, CV_8UC3);
}

}  // namespace ego3dpose::sim
