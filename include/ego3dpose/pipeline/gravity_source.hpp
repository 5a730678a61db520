#pragma once
// Which way is down at a frame's capture time, from the headset's IMU (issue 35): the pipeline
// asks for every pair and hands the answer to the model with the pose (PoseFrame::down_device).
// No answer (no IMU, no sample near the frame, a stalled or unplugged IMU) and the pose goes on
// camera-only for that frame; the next frame asks again.
//
// Thread contract: down_in_device() from the inference thread only.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/capture/frame.hpp>
#include <ego3dpose/core/attitude.hpp>
#include <ego3dpose/core/imu.hpp>

namespace ego3dpose::pipeline {

class GravitySource {
 public:
  virtual ~GravitySource() = default;
  // Unit down in the rig's device frame at the pair's capture time, or nullopt.
  virtual std::optional<Eigen::Vector3d> down_in_device(const capture::StereoFrame& frame) = 0;
  virtual std::string describe() const = 0;
};

// The IMU of a recording (EuRoC mav0/imu0): the attitude filter runs over the samples once, in
// time order, and each recorded frame time keeps the filter's down there, as a live filter would
// have it when the frame reaches inference (samples up to `lookahead_ns` after the frame are in).
// A replayed pair finds its own by its recorded time (StereoFrame::recorded_ns); a frame the IMU
// does not cover (a gap, before its first sample) has none.
class RecordedGravity final : public GravitySource {
 public:
  RecordedGravity(const std::vector<ImuSample>& imu, const std::vector<int64_t>& frame_times_ns,
                  std::string name, AttitudeConfig attitude = {},
                  int64_t lookahead_ns = 10'000'000);
  std::optional<Eigen::Vector3d> down_in_device(const capture::StereoFrame& frame) override;
  std::string describe() const override { return name_; }
  // How many of the recording's frames have a down.
  size_t frames_with_down() const;

 private:
  std::vector<int64_t> times_ns_;                      // ascending
  std::vector<std::optional<Eigen::Vector3d>> downs_;  // per time
  std::string name_;
};

}  // namespace ego3dpose::pipeline
