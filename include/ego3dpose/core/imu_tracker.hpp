#pragma once
// Gravity at a camera frame's timestamp (issue 35): IMU samples go through the attitude filter as
// they arrive, the recent filter states are kept, and a frame asks for gravity at its own
// capture time, interpolated between the states around it (or carried forward by the last rate
// for a frame just after the newest sample). One clock: IMU and frame timestamps must both be
// CLOCK_MONOTONIC (recordings: their own timeline).
//
// When the IMU has said nothing for `stale_after_ns` around a frame (stalled, unplugged, all
// garbage), at() is invalid and the caller goes on camera-only; it is valid again as soon as
// samples come back.
//
// Thread contract: thread-bound.

#include <cstdint>
#include <deque>

#include <ego3dpose/core/attitude.hpp>
#include <ego3dpose/core/imu.hpp>

namespace ego3dpose {

struct GravityAtFrame {
  bool valid = false;
  Eigen::Vector3d down_in_device = Eigen::Vector3d::Zero();  // unit vector towards the ground
  Eigen::Vector3d rate_rad_s = Eigen::Vector3d::Zero();      // the head's angular rate
};

class ImuTracker {
 public:
  explicit ImuTracker(AttitudeConfig config = {}, int64_t stale_after_ns = 50'000'000,
                      int64_t history_ns = 1'000'000'000);

  // A sample, in time order; NaN, repeated or out-of-order samples are ignored (counted).
  void add(const ImuSample& sample);
  GravityAtFrame at(int64_t t_ns) const;

  uint64_t rejected() const { return filter_.rejected(); }
  uint64_t gaps() const { return filter_.gaps(); }

 private:
  struct State {
    int64_t t_ns;
    Eigen::Quaterniond attitude;
    Eigen::Vector3d rate;
  };
  AttitudeFilter filter_;
  int64_t stale_after_ns_;
  int64_t history_ns_;
  std::deque<State> states_;
};

}  // namespace ego3dpose
