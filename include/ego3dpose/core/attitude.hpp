#pragma once
// Gravity and attitude from a 6-axis IMU (issue 35): a Mahony complementary filter with gyro
// bias estimation. The gyroscope carries the attitude between samples; the accelerometer pulls
// "up" back towards the specific force when it is close to 1 g (during a jump or a fast head
// movement it is not gravity, and is not used). There is no magnetometer, so the heading (yaw
// about the world's up) is the gyroscope's integral: it starts at 0 and drifts; gravity and the
// head's rates do not.
//
// Thread contract: thread-bound.

#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <ego3dpose/core/imu.hpp>

namespace ego3dpose {

struct AttitudeConfig {
  double kp = 2.0;         // rad/s of correction per rad of tilt error (~0.5 s time constant)
  double ki = 0.2;         // bias learning (rad/s² per rad): a ~10 s time constant
  double start_kp = 20.0;  // for the first `start_s`: levels from a stationary start at once
  double start_s = 0.5;
  double accel_band = 0.15;  // the accelerometer is used while | |f| / g - 1 | is below this
  double max_gap_s = 0.1;    // a longer gap between samples re-levels from the accelerometer
};

class AttitudeFilter {
 public:
  enum class Outcome {
    kInitialised,  // the first usable sample (or the first after a gap): levelled from it
    kUpdated,
    kRejected,  // NaN or infinite values, a timestamp not after the last: ignored
  };

  explicit AttitudeFilter(AttitudeConfig config = {});

  Outcome update(const ImuSample& sample);
  bool ready() const { return initialised_; }

  // R_world_from_device, world z up; heading arbitrary (see above).
  const Eigen::Quaterniond& attitude() const { return q_; }
  // Unit vector towards the ground, in the device frame.
  Eigen::Vector3d down_in_device() const;
  // The device's angular rate (gyroscope minus the estimated bias), device frame, rad/s.
  const Eigen::Vector3d& rate_rad_s() const { return rate_; }
  const Eigen::Vector3d& gyro_bias() const { return bias_; }
  int64_t last_t_ns() const { return last_t_ns_; }
  uint64_t rejected() const { return rejected_; }
  uint64_t gaps() const { return gaps_; }

 private:
  bool level_from(const Eigen::Vector3d& accel);

  AttitudeConfig config_;
  bool initialised_ = false;
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d bias_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d rate_ = Eigen::Vector3d::Zero();
  int64_t last_t_ns_ = 0;
  int64_t start_t_ns_ = 0;
  bool have_last_ = false;
  uint64_t rejected_ = 0;
  uint64_t gaps_ = 0;
};

}  // namespace ego3dpose
