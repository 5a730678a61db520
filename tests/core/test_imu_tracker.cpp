// Gravity at camera frames' timestamps from an IMU running at its own rate: interpolated between
// samples, invalid while the IMU is silent (the daemon then goes camera-only), valid again when
// samples come back.
#include <cmath>

#include <gtest/gtest.h>

#include <ego3dpose/core/imu_tracker.hpp>

#include "support/head_motion.hpp"

namespace ego3dpose {
namespace {

using test::angle_deg;

Eigen::Vector3d true_down(const Trajectory& trajectory, int64_t t_ns) {
  return trajectory(t_ns).R_world_from_device.conjugate() * -Eigen::Vector3d::UnitZ();
}

TEST(ImuTracker, GravityAtFrameTimesBetweenSamplesFollowsTheHead) {
  const Trajectory head = test::fast_head_turns();
  ImuErrors unit(ImuSpec::bmi088(), 3);
  ImuTracker tracker;
  double sum_sq = 0;
  int frames = 0;
  // The IMU at 200 Hz; frames at 30 Hz, 1.7 ms after a sample boundary (unrelated clocks).
  int64_t next_frame = 2'001'700'000;
  for (int64_t t = 0; t < 20'000'000'000; t += 5'000'000) {
    tracker.add(unit.apply(ideal_imu_sample(head, t), 0.005));
    while (next_frame <= t) {
      const GravityAtFrame g = tracker.at(next_frame);
      ASSERT_TRUE(g.valid) << "at " << next_frame;
      const double err = angle_deg(g.down_in_device, true_down(head, next_frame));
      sum_sq += err * err;
      ++frames;
      next_frame += 33'333'333;
    }
  }
  EXPECT_GT(frames, 500);
  // The filter's own error through these turns is about 2° RMS (test_attitude); interpolating
  // to the frames' times adds little to it.
  EXPECT_LT(std::sqrt(sum_sq / frames), 2.5);
}

TEST(ImuTracker, ASilentImuMakesFramesCameraOnlyUntilSamplesComeBack) {
  const Trajectory head = test::fast_head_turns();
  ImuErrors unit(ImuSpec::bmi088(), 4);
  ImuTracker tracker;
  EXPECT_FALSE(tracker.at(0).valid) << "no samples yet";
  for (int64_t t = 0; t < 3'000'000'000; t += 5'000'000)
    tracker.add(unit.apply(ideal_imu_sample(head, t), 0.005));
  const int64_t last = 2'995'000'000;
  EXPECT_TRUE(tracker.at(last + 20'000'000).valid) << "just after the newest: carried forward";
  EXPECT_LT(
      angle_deg(tracker.at(last + 20'000'000).down_in_device, true_down(head, last + 20'000'000)),
      6.0)
      << "the filter's own error (2-5° at the fastest turns) and 20 ms carried by the last rate";
  EXPECT_FALSE(tracker.at(last + 60'000'000).valid) << "stalled: camera-only";
  // Samples come back after a second: valid again, and levelled.
  for (int64_t t = 4'000'000'000; t < 5'000'000'000; t += 5'000'000)
    tracker.add(unit.apply(ideal_imu_sample(head, t), 0.005));
  EXPECT_EQ(tracker.gaps(), 1u);
  EXPECT_TRUE(tracker.at(4'990'000'000).valid);
  EXPECT_LT(angle_deg(tracker.at(4'990'000'000).down_in_device, true_down(head, 4'990'000'000)),
            5.0);
  EXPECT_FALSE(tracker.at(3'500'000'000).valid) << "inside the hole";
  // Garbage is ignored, not taken for gravity.
  ImuSample garbage = ideal_imu_sample(head, 5'000'000'000);
  garbage.accel_m_s2.z() = std::nan("");
  tracker.add(garbage);
  EXPECT_EQ(tracker.rejected(), 1u);
}

}  // namespace
}  // namespace ego3dpose
