#pragma once
// A head-mounted IMU (issue 35): its samples, what an ideal one measures along a trajectory, and
// the errors of a real MEMS part drawn once per unit (per subject in synth) and per sample.
//
// Frames: the world is the sim's (right-handed, z up, metres); the IMU measures in the rig's
// device frame (core/rig.hpp). The accelerometer reads specific force f = R_device_from_world *
// (a - g), g = (0, 0, -kGravity): a unit at rest reads kGravity along the world's up. The
// gyroscope reads the device's angular rate in the device frame (rad/s).
//
// Thread contract: values and pure functions; an ImuErrors is thread-bound (it holds random
// state).

#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ego3dpose {

inline constexpr double kGravity = 9.80665;  // m/s², standard gravity

struct ImuSample {
  int64_t t_ns = 0;  // CLOCK_MONOTONIC (recordings) or sequence time (synth)
  Eigen::Vector3d gyro_rad_s = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_m_s2 = Eigen::Vector3d::Zero();
};

// The device's pose at a time: R_world_from_device and its origin in the world.
struct DevicePose {
  Eigen::Quaterniond R_world_from_device = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_device_in_world = Eigen::Vector3d::Zero();
};
// A trajectory that can be evaluated at any time inside it; it must be smooth (twice
// differentiable in position, once in rotation) for the IMU it implies to be meaningful.
using Trajectory = std::function<DevicePose(int64_t t_ns)>;

// A smooth trajectory through device poses sampled at `times_ns` (increasing; at least 2): a
// natural cubic spline of the positions and of the quaternions' components (signs made
// continuous, renormalised), so it is twice differentiable and an IMU along it is defined
// between the samples (synth's 30 Hz frames, a recording's poses). Just past the ends the end
// segments' cubics go on (for differences taken at the first and last pose). Throws
// std::invalid_argument for fewer than 2 samples or times not increasing.
Trajectory spline_trajectory(const std::vector<int64_t>& times_ns,
                             const std::vector<DevicePose>& poses);

// What an ideal IMU rigidly on the device reads at t_ns: rates and acceleration by central
// differences over `step_ns` (1 ms: well below the motion's time scales, far above rounding).
ImuSample ideal_imu_sample(const Trajectory& trajectory, int64_t t_ns, int64_t step_ns = 1'000'000);

// Samples every 1e9 / rate_hz ns from t0_ns (included) to t1_ns (included when on the grid).
std::vector<ImuSample> ideal_imu_samples(const Trajectory& trajectory, int64_t t0_ns, int64_t t1_ns,
                                         double rate_hz);

// A MEMS IMU's error figures, as its datasheet gives them (docs/datasets.md "IMU").
struct ImuSpec {
  double gyro_noise_density = 0.0;      // rad/s/√Hz
  double gyro_bias_initial = 0.0;       // rad/s, 1 σ of the turn-on bias
  double gyro_bias_random_walk = 0.0;   // rad/s/√s
  double accel_noise_density = 0.0;     // m/s²/√Hz
  double accel_bias_initial = 0.0;      // m/s², 1 σ
  double accel_bias_random_walk = 0.0;  // m/s²/√s
  double scale_error = 0.0;             // 1 σ, fraction (per axis, both sensors)
  double misalignment_rad = 0.0;        // 1 σ, cross-axis angle (per axis pair)
  // The class of Bosch's BMI088 (datasheet BST-BMI088-DS001): gyroscope noise density
  // 0.014 °/s/√Hz and zero-rate offset ±1 °/s; accelerometer noise density 175 µg/√Hz (the
  // ±3 g range; revisions give 160-175) and zero-g offset ±20 mg; sensitivity and cross-axis
  // errors of about 1 %. Datasheets do not give the bias random walks: taken here as 1e-4 rad/s/√s
  // and 4e-4 m/s²/√s, the in-run instability of consumer parts of this class (docs/datasets.md
  // "IMU").
  static ImuSpec bmi088();
};

// One unit's errors: fixed at construction (turn-on bias, scale, misalignment), then advanced
// per sample (white noise, bias random walk).
class ImuErrors {
 public:
  ImuErrors(const ImuSpec& spec, uint64_t seed);
  // The sample this unit reports for the ideal one; `dt_s` since its previous sample (the bias
  // walks that long; the noise is that of a 1/dt sample rate).
  ImuSample apply(const ImuSample& ideal, double dt_s);

  const Eigen::Vector3d& gyro_bias() const { return gyro_bias_; }
  const Eigen::Vector3d& accel_bias() const { return accel_bias_; }

 private:
  ImuSpec spec_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Eigen::Vector3d gyro_bias_, accel_bias_;
  Eigen::Matrix3d gyro_gain_, accel_gain_;  // scale and misalignment

  Eigen::Vector3d gaussian3();
};

}  // namespace ego3dpose
