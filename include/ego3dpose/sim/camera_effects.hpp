#pragma once
// What a real head-mounted fisheye module does to its images beyond the optics the renderer
// models: motion blur from the head turning during the exposure, sensor noise that grows with
// the signal (shot noise) on top of a read-noise floor, and auto-exposure that drifts over a
// take instead of jumping from frame to frame. The per-frame photometric jitter of
// AugmentOptions (gain, colour, Gaussian blur, JPEG) still applies after these.
//
// Thread contract: RotationBlur is immutable after construction; apply() may run on several
// threads at once. The free functions have no shared state.

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace ego3dpose {
class CameraModel;
}

namespace ego3dpose::sim {

struct CameraEffectsOptions {
  bool enabled = false;  // off: images as before (the rendered benchmarks stay reproducible)
  // Exposure time of a take, drawn per sequence (log-uniform): bright outdoor scenes expose for
  // about 1 ms, dim rooms for 10–20 ms. The blur is the rotation during it.
  double exposure_min_s = 0.001;
  double exposure_max_s = 0.016;
  // Noise, 0..255 scale, drawn per sequence: σ² = read² + shot · intensity.
  double read_noise_max = 3.0;
  double shot_noise_max = 0.5;
  // Auto-exposure: the take's gain drifts smoothly by up to ± this (relative), with a period of
  // 1–4 s, both cameras together.
  double exposure_drift = 0.15;
};

// The effects one take is shot with, both cameras alike (they are synchronised).
struct TakeCameraEffects {
  double exposure_s = 0.0;
  double read_noise = 0.0;
  double shot_noise = 0.0;
  double drift_amplitude = 0.0;
  double drift_period_s = 2.0;
  double drift_phase = 0.0;
  // The gain at time t (seconds from the take's start).
  double gain_at(double t_s) const;
};

// Draws a take's effects (deterministic for the generator).
TakeCameraEffects draw_take_effects(const CameraEffectsOptions& options, std::mt19937_64& rng);

// Blur from the camera rotating during the exposure. Each pixel's image motion per radian of
// rotation about the camera's x, y and z axes is worked out once from the camera model; a
// frame's blur is then the image averaged along the motion its angular velocity gives, so it
// follows the fisheye's geometry (strongest where the lens magnifies most, curved paths).
class RotationBlur {
 public:
  explicit RotationBlur(const CameraModel& camera);

  // `omega_cam`: the camera's angular velocity (rad/s) in its own frame (x right, y down, z
  // forward); `exposure_s`: the exposure. Leaves pixels outside the image circle alone.
  void apply(cv::Mat& bgr, const Eigen::Vector3d& omega_cam, double exposure_s) const;

  // Image motion (pixels) of a pixel for a small rotation `angle_cam` (radians, camera frame).
  Eigen::Vector2f pixel_motion(int x, int y, const Eigen::Vector3d& angle_cam) const;

 private:
  int width_ = 0, height_ = 0;
  // Per pixel, pixels per radian about x, y, z: (du, dv) for each axis; zero outside the circle.
  std::vector<Eigen::Matrix<float, 2, 3>> flow_;
};

// Signal-dependent sensor noise (σ² = read² + shot · I, I on the 0..255 scale), in place.
void add_sensor_noise(cv::Mat& bgr, double read_noise, double shot_noise, uint64_t seed);

}  // namespace ego3dpose::sim
