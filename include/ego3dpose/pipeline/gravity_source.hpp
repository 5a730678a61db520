#pragma once
// Which way is down at a frame's capture time, from the headset's IMU (issue 35): the pipeline
// asks for every pair and hands the answer to the model with the pose (PoseFrame::down_device).
// No answer (no IMU, no sample near the frame, a stalled or unplugged IMU) and the pose goes on
// camera-only for that frame; the next frame asks again.
//
// Thread contract: down_in_device() from the inference thread only.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/capture/frame.hpp>
#include <ego3dpose/capture/iio.hpp>
#include <ego3dpose/core/attitude.hpp>
#include <ego3dpose/core/imu.hpp>
#include <ego3dpose/core/imu_tracker.hpp>

namespace ego3dpose::pipeline {

class GravitySource {
 public:
  virtual ~GravitySource() = default;
  // Unit down in the rig's device frame at the pair's capture time, or nullopt.
  virtual std::optional<Eigen::Vector3d> down_in_device(const capture::StereoFrame& frame) = 0;
  virtual std::string describe() const = 0;
  // What the status message's `imu` object reports besides the pipeline's poses_without_down
  // (docs/protocol.md "status"); none by default.
  virtual std::map<std::string, uint64_t> counters() const { return {}; }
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

// The headset's own IMU, live, through Linux IIO (capture::IioImu). A reader thread turns each
// sample into the rig's device frame (R_device_from_imu: the IMU's axes as mounted) and runs the
// attitude filter; a pair asks for down at its capture time (StereoFrame::timestamp_ns, the
// CLOCK_MONOTONIC the IMU is told to stamp with). A stalled IMU leaves frames without down after
// ImuTracker's 50 ms; a lost one (unplugged, read errors) is reopened every `retry_ms`, and
// frames go camera-only meanwhile. Each loss and return is logged once.
//
// Thread contract: down_in_device() and stats() from any thread; the reader thread is its own.
class LiveGravity final : public GravitySource {
 public:
  LiveGravity(capture::IioSyscalls& sys, capture::IioImuOptions options,
              const Eigen::Matrix3d& R_device_from_imu, AttitudeConfig attitude = {},
              int retry_ms = 1000);
  ~LiveGravity() override;
  LiveGravity(const LiveGravity&) = delete;
  LiveGravity& operator=(const LiveGravity&) = delete;

  std::optional<Eigen::Vector3d> down_in_device(const capture::StereoFrame& frame) override;
  std::string describe() const override;
  // connected (1 while samples arrive), samples, rejected, losses: Stats as numbers.
  std::map<std::string, uint64_t> counters() const override;

  struct Stats {
    bool connected = false;
    uint64_t samples = 0;
    uint64_t rejected = 0;  // by the reader (garbage, time) and the filter
    uint64_t losses = 0;    // times the device was lost or could not be opened after working
    std::string last_error;
  };
  Stats stats() const;

 private:
  void run();

  capture::IioImu imu_;
  Eigen::Matrix3d R_device_from_imu_;
  int retry_ms_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  ImuTracker tracker_;
  Stats stats_;
  std::string name_ = "the IIO IMU";
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace ego3dpose::pipeline
