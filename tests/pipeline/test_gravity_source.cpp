// Down for each replayed frame from its recording's IMU, and the pipeline handing it on with the
// pose, camera-only where there is none.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/capture/iio_emulator.hpp>
#include <ego3dpose/core/clock.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/gravity_source.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

#include "support/frame_sources.hpp"
#include "support/head_motion.hpp"

namespace ego3dpose::pipeline {
namespace {

using namespace std::chrono_literals;

Eigen::Vector3d true_down(const Trajectory& trajectory, int64_t t_ns) {
  return trajectory(t_ns).R_world_from_device.conjugate() * Eigen::Vector3d(0.0, 0.0, -1.0);
}

capture::StereoFrame recorded_frame(int64_t recorded_ns) {
  capture::StereoFrame f;
  f.recorded_ns = recorded_ns;
  return f;
}

TEST(RecordedGravity, EachRecordedFrameGetsTheFiltersDownAndAGapGetsNone) {
  const Trajectory head = test::fast_head_turns();
  std::vector<ImuSample> imu = ideal_imu_samples(head, 0, 6'000'000'000, 200.0);
  // The IMU says nothing from 3.5 to 4.0 s (a stall).
  imu.erase(std::remove_if(imu.begin(), imu.end(),
                           [](const ImuSample& s) {
                             return s.t_ns > 3'500'000'000 && s.t_ns < 4'000'000'000;
                           }),
            imu.end());
  // Frames from 2 s on: the filter has levelled (AttitudeFilter's tests).
  std::vector<int64_t> frames;
  for (int64_t t = 2'000'000'000; t <= 6'000'000'000; t += 66'666'667)
    frames.push_back(t);
  RecordedGravity gravity(imu, frames, "test IMU");
  size_t with = 0, in_gap_with = 0;
  for (int64_t t : frames) {
    const auto down = gravity.down_in_device(recorded_frame(t));
    if (t > 3'560'000'000 && t < 4'000'000'000) {  // more than 50 ms into the stall
      in_gap_with += down ? 1 : 0;
      continue;
    }
    if (t > 4'000'000'000 && t < 4'500'000'000) continue;  // the filter levels again
    ASSERT_TRUE(down) << t;
    EXPECT_LT(test::angle_deg(*down, true_down(head, t)), 5.0) << t;
    ++with;
  }
  EXPECT_EQ(in_gap_with, 0U);
  EXPECT_GT(with, 40U);
  EXPECT_LT(gravity.frames_with_down(), frames.size());
  // A frame the recording does not have (a live one) gets none.
  EXPECT_FALSE(gravity.down_in_device(recorded_frame(frames[3] + 1)));
}

// A source of frames 33 ms apart whose recorded times are their own.
class TimedFrames final : public capture::FrameSource {
 public:
  explicit TimedFrames(int count) : count_(count) {}
  capture::StartResult start() override { return {}; }
  capture::NextResult next(std::chrono::nanoseconds) override {
    capture::NextResult r;
    if (sent_ == count_) {
      r.status = capture::FrameStatus::kEndOfStream;
      return r;
    }
    r.status = capture::FrameStatus::kOk;
    r.frame.left = cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(60));
    r.frame.right = cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(190));
    r.frame.timestamp_ns = r.frame.recorded_ns = 1'000'000'000 + sent_ * 33'000'000;
    r.frame.sequence = static_cast<uint64_t>(sent_++);
    return r;
  }
  void stop() override {}
  capture::DropCounters counters() const override { return {}; }
  std::string describe() const override { return "timed"; }

 private:
  int count_;
  int sent_ = 0;
};

// What the model was given, frame by frame.
class DownRecordingModel final : public PoseModel {
 public:
  void estimate(const float*, PoseFrame& out) override {
    seen.push_back(out.down_device);
    // As the daemon's model does: down in the joints' axes where it is known.
    if (out.has_down()) out.down_joints = out.down_device;
    out.valid = true;
  }
  std::vector<std::array<float, 3>> seen;
};

class NullSink final : public PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>& pose) override {
    downs.push_back(pose->down_device);
    joint_downs.push_back(pose->down_joints);
  }
  void publish_status(const PipelineStatus& status) override { last_status = status; }
  std::vector<std::array<float, 3>> downs, joint_downs;
  PipelineStatus last_status;
};

TEST(Pipeline, PosesCarryDownFromTheGravitySourceAndGoOnWithoutIt) {
  // An IMU held still, pitched 40° down, that stops after 0.1 s of frames.
  const Trajectory head = test::still(40 * test::kDeg);
  const std::vector<ImuSample> imu = ideal_imu_samples(head, 0, 1'110'000'000, 200.0);
  std::vector<int64_t> times;
  for (int i = 0; i < 8; ++i)
    times.push_back(1'000'000'000 + i * 33'000'000);
  RecordedGravity gravity(imu, times, "still IMU");
  TimedFrames source(8);
  const StereoRig rig = test::square_rig(64);
  preproc::PreprocConfig pc;
  pc.output_size = 16;
  preproc::StereoPreprocessor pre(rig, pc);
  DownRecordingModel model;
  NullSink sink;
  PipelineConfig config;
  config.pose_pool = 2;  // pooled poses are reused: none may keep an earlier frame's down
  Pipeline pipeline(source, pre, model, {&sink}, config);
  pipeline.set_gravity_source(&gravity);
  while (pipeline.step(10ms) == Pipeline::StepResult::kPose) {
  }

  ASSERT_EQ(model.seen.size(), 8U);
  const Eigen::Vector3d truth = true_down(head, 0);
  size_t known = 0;
  for (size_t i = 0; i < 8; ++i) {
    const auto& d = model.seen[i];
    // The published pose says what the model was told (NaN for unknown).
    for (size_t k = 0; k < 3; ++k)
      EXPECT_TRUE(d[k] == sink.downs[i][k] ||
                  (d[k] != d[k] && sink.downs[i][k] != sink.downs[i][k]));
    const bool has = d[0] == d[0];
    if (i < 4) {
      ASSERT_TRUE(has) << i;
      EXPECT_LT(test::angle_deg(Eigen::Vector3d(d[0], d[1], d[2]), truth), 1.0);
    }
    if (i >= 6) {
      EXPECT_FALSE(has) << i;  // 60 ms past the last sample
      EXPECT_TRUE(std::isnan(sink.joint_downs[i][0])) << i;
    }
    known += has ? 1 : 0;
  }
  EXPECT_EQ(pipeline.poses_without_down(), 8U - known);
  // The status at the end of the stream says so too (docs/protocol.md "status").
  EXPECT_EQ(sink.last_status.imu.at("poses_without_down"), 8U - known);
}

}  // namespace
namespace {

// Waits up to 5 s for `condition` (the reader thread runs in real time).
template <typename Condition>
bool eventually(Condition condition) {
  for (int i = 0; i < 500; ++i) {
    if (condition()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return condition();
}

capture::StereoFrame live_frame() {
  capture::StereoFrame f;
  f.timestamp_ns = monotonic_now_ns() - 5'000'000;  // captured 5 ms ago
  return f;
}

}  // namespace

TEST(LiveGravity, DownComesFromTheImuTurnedIntoTheDevicesFrame) {
  capture::IioEmulator emu(capture::EmulatorClock::kReal);
  capture::EmulatedImuSpec spec;
  spec.rate_hz = 200;
  spec.rates_hz = {200};
  // The unit rests tilted: its z axis 30° from up, towards its +y.
  const double tilt = 30.0 * M_PI / 180.0;
  spec.motion = [tilt](int64_t t_ns) {
    ImuSample s;
    s.t_ns = t_ns;
    s.accel_m_s2 = Eigen::Vector3d(0, kGravity * std::sin(tilt), kGravity * std::cos(tilt));
    return s;
  };
  emu.add_imu(spec);
  // Mounted with its x along the device's z, y along x, z along y.
  Eigen::Matrix3d R_device_from_imu;
  R_device_from_imu << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  LiveGravity gravity(emu, {}, R_device_from_imu);
  const Eigen::Vector3d expected =
      -(R_device_from_imu * Eigen::Vector3d(0, std::sin(tilt), std::cos(tilt)));
  ASSERT_TRUE(eventually([&] { return gravity.down_in_device(live_frame()).has_value(); }));
  // The filter levels from a stationary start within its start-up time.
  ASSERT_TRUE(eventually([&] {
    const auto down = gravity.down_in_device(live_frame());
    return down && std::acos(std::clamp(down->dot(expected), -1.0, 1.0)) < 1.0 * M_PI / 180.0;
  })) << gravity.down_in_device(live_frame()).value_or(Eigen::Vector3d::Zero()).transpose();
  EXPECT_TRUE(gravity.stats().connected);
  EXPECT_NE(gravity.describe().find("bmi160: iio:device0"), std::string::npos)
      << gravity.describe();
  EXPECT_EQ(emu.stats("bmi160").timestamp_clock, "monotonic");
}

TEST(LiveGravity, AnUnpluggedImuGoesCameraOnlyAndComesBack) {
  capture::IioEmulator emu(capture::EmulatorClock::kReal);
  emu.add_imu(capture::EmulatedImuSpec{});
  LiveGravity gravity(emu, {}, Eigen::Matrix3d::Identity(), {}, 50);
  ASSERT_TRUE(eventually([&] { return gravity.down_in_device(live_frame()).has_value(); }));
  emu.unplug("bmi160");
  ASSERT_TRUE(eventually([&] { return !gravity.down_in_device(live_frame()).has_value(); }));
  EXPECT_TRUE(
      eventually([&] { return gravity.stats().losses == 1 && !gravity.stats().connected; }));
  // While it is gone, the reopening says what is missing.
  EXPECT_NE(gravity.stats().last_error.find("no IIO IMU"), std::string::npos)
      << gravity.stats().last_error;
  EXPECT_EQ(gravity.counters().at("connected"), 0u);
  emu.replug("bmi160");
  ASSERT_TRUE(eventually([&] { return gravity.down_in_device(live_frame()).has_value(); }));
  EXPECT_TRUE(gravity.stats().connected);
  EXPECT_EQ(gravity.stats().losses, 1u);
  // What the status message's `imu` object reports.
  const auto counters = gravity.counters();
  EXPECT_EQ(counters.at("connected"), 1u);
  EXPECT_EQ(counters.at("losses"), 1u);
  EXPECT_GT(counters.at("samples"), 0u);
}

TEST(LiveGravity, AStalledImuGivesNoDownAndNoImuAtAllIsSaid) {
  capture::IioEmulator emu(capture::EmulatorClock::kReal);
  {
    LiveGravity none(emu, {}, Eigen::Matrix3d::Identity(), {}, 50);
    ASSERT_TRUE(eventually([&] { return !none.stats().last_error.empty(); }));
    EXPECT_NE(none.stats().last_error.find("no IIO IMU"), std::string::npos);
    EXPECT_FALSE(none.down_in_device(live_frame()).has_value());
  }  // and it stops promptly
  emu.add_imu(capture::EmulatedImuSpec{});
  LiveGravity gravity(emu, {}, Eigen::Matrix3d::Identity(), {}, 50);
  ASSERT_TRUE(eventually([&] { return gravity.down_in_device(live_frame()).has_value(); }));
  emu.stall("bmi160", true);
  EXPECT_TRUE(eventually([&] { return !gravity.down_in_device(live_frame()).has_value(); }));
  emu.stall("bmi160", false);
  EXPECT_TRUE(eventually([&] { return gravity.down_in_device(live_frame()).has_value(); }));
}

}  // namespace ego3dpose::pipeline
