// The joints → humanoid bone rotations solver: rest in, rest out; the rotations, applied to the
// rest skeleton, point every bone where the estimate does.
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/publish/humanoid.hpp>

#include "support/avatar_poses.hpp"

namespace ego3dpose::publish {
namespace {

using Eigen::Vector3d;

// A 45°-down camera on an upright head (the default rig's left camera).
Eigen::Matrix3d pitched_camera() {
  return Eigen::AngleAxisd(-M_PI / 4, Vector3d::UnitX()).toRotationMatrix();
}

// Joints given in avatar axes (pelvis at the origin), stored as the camera would see them.
PoseFrame from_avatar(const std::vector<std::pair<std::string, Vector3d>>& joints,
                      const Eigen::Matrix3d& avatar_from_cam) {
  PoseFrame pose;
  const Eigen::Matrix3d cam_from_avatar = avatar_from_cam.inverse();
  for (const auto& [name, p] : joints) {
    const auto i = static_cast<size_t>(unrealego_skeleton().index_of(name)) * 3;
    const Vector3d c = cam_from_avatar * p;
    for (int k = 0; k < 3; ++k)
      pose.joints_m[i + static_cast<size_t>(k)] = static_cast<float>(c[k]);
  }
  pose.valid = true;
  return pose;
}

using test::t_pose;

TEST(Humanoid, ATPoseGivesRestRotationsWhateverTheCameraPitch) {
  const std::vector<std::pair<std::string, Vector3d>> joints = t_pose();
  // The feet point slightly down in this T-pose; level them for an exact rest.
  auto level = joints;
  for (auto& [name, p] : level)
    if (name.rfind("ball", 0) == 0) p.y() = -0.88;
  for (const Eigen::Matrix3d& device_from_cam :
       {Eigen::Matrix3d::Identity().eval(), pitched_camera()}) {
    const Eigen::Matrix3d a = avatar_from_camera(device_from_cam);
    const HumanoidPose h = solve_humanoid(from_avatar(level, a), a);
    for (int b = 0; b < kNumHumanoidBones; ++b) {
      EXPECT_NEAR(
          h.local_rotation[static_cast<size_t>(b)].angularDistance(Eigen::Quaterniond::Identity()),
          0.0, 1e-6)
          << bone_name(static_cast<HumanoidBone>(b));
    }
    EXPECT_NEAR(h.local_position[static_cast<size_t>(HumanoidBone::kHips)].y(), 0.88, 1e-6);
  }
}

TEST(Humanoid, RotationsAppliedToTheRestSkeletonReproduceTheEstimatedBoneDirections) {
  std::mt19937 rng(4);
  std::normal_distribution<double> jitter(0.0, 0.08);
  const Eigen::Matrix3d a = avatar_from_camera(pitched_camera());
  for (int trial = 0; trial < 50; ++trial) {
    auto joints = t_pose();
    for (auto& [name, p] : joints)
      p += Vector3d(jitter(rng), jitter(rng), jitter(rng)) * 2.0;
    const PoseFrame pose = from_avatar(joints, a);
    const HumanoidPose h = solve_humanoid(pose, a);
    const auto joint = [&](const std::string& name) {
      for (const auto& [n, p] : joints)
        if (n == name) return p;
      throw std::logic_error(name);
    };
    // Forward kinematics: global = parent's global × local, from the hips down.
    std::array<Eigen::Quaterniond, kNumHumanoidBones> global;
    for (int b = 0; b < kNumHumanoidBones; ++b) {
      const auto bone = static_cast<HumanoidBone>(b);
      const auto i = static_cast<size_t>(b);
      global[i] = bone == HumanoidBone::kHips
                      ? h.local_rotation[i]
                      : global[static_cast<size_t>(bone_parent(bone))] * h.local_rotation[i];
      EXPECT_NEAR(global[i].angularDistance(h.global_rotation[i]), 0.0, 1e-9);
    }
    const struct {
      HumanoidBone bone;
      const char *from, *to;
    } aimed[] = {{HumanoidBone::kLeftUpperArm, "upperarm_l", "lowerarm_l"},
                 {HumanoidBone::kRightUpperArm, "upperarm_r", "lowerarm_r"},
                 {HumanoidBone::kLeftLowerArm, "lowerarm_l", "hand_l"},
                 {HumanoidBone::kRightLowerArm, "lowerarm_r", "hand_r"},
                 {HumanoidBone::kLeftUpperLeg, "thigh_l", "calf_l"},
                 {HumanoidBone::kRightUpperLeg, "thigh_r", "calf_r"},
                 {HumanoidBone::kLeftLowerLeg, "calf_l", "foot_l"},
                 {HumanoidBone::kRightLowerLeg, "calf_r", "foot_r"},
                 {HumanoidBone::kLeftFoot, "foot_l", "ball_l"},
                 {HumanoidBone::kRightFoot, "foot_r", "ball_r"},
                 {HumanoidBone::kNeck, "neck_01", "head"}};
    for (const auto& b : aimed) {
      const Vector3d want = (joint(b.to) - joint(b.from)).normalized();
      const Vector3d got = global[static_cast<size_t>(b.bone)] * rest_direction(b.bone);
      EXPECT_NEAR((got - want).norm(), 0.0, 1e-6) << bone_name(b.bone);
    }
    const Vector3d spine = global[static_cast<size_t>(HumanoidBone::kSpine)] * Vector3d::UnitY();
    EXPECT_NEAR((spine - joint("neck_01").normalized()).norm(), 0.0, 1e-6);
    // The head keeps the device's orientation: upright, forward.
    EXPECT_NEAR(global[static_cast<size_t>(HumanoidBone::kHead)].angularDistance(
                    Eigen::Quaterniond::Identity()),
                0.0, 1e-6);
  }
}

// The avatar's space (Unity axes) → the device's (OpenCV-like: x right, y down, z forward) of a
// headset pitched `pitch` down, its yaw the avatar's.
Eigen::Matrix3d avatar_from_device_pitched(double pitch) {
  Eigen::Matrix3d r;
  r.col(0) = Vector3d::UnitX();                                  // right
  r.col(1) = Vector3d(0.0, -std::cos(pitch), -std::sin(pitch));  // down, tipped back
  r.col(2) = Vector3d(0.0, -std::sin(pitch), std::cos(pitch));   // forward, tipped down
  return r;
}

// With the IMU's down, looking down leaves the avatar upright and pitches only its head; without
// it the whole body leans back by the head's pitch (docs/clients.md).
TEST(Humanoid, WithDownTheAvatarStaysUprightWhenTheWearerLooksDown) {
  const double pitch = 40.0 * M_PI / 180.0;
  const Eigen::Matrix3d device_from_cam = pitched_camera();
  const Eigen::Matrix3d avatar_from_device = avatar_from_device_pitched(pitch);
  // A person standing upright, seen through the pitched headset's camera.
  const PoseFrame pose = from_avatar(t_pose(), avatar_from_device * device_from_cam);
  const Vector3d down_in_device = avatar_from_device.inverse() * -Vector3d::UnitY();
  const Vector3d down_in_cam = device_from_cam.transpose() * down_in_device;

  const Eigen::Matrix3d upright = gravity_aligned_avatar_from_camera(down_in_cam, device_from_cam);
  EXPECT_NEAR((upright - avatar_from_device * device_from_cam).norm(), 0.0, 1e-9);
  const Eigen::Quaterniond head = head_in_avatar(upright, device_from_cam);
  const HumanoidPose h = solve_humanoid(pose, upright, &head);
  const auto tilt_deg = [&](HumanoidBone bone) {
    const Vector3d d = h.global_rotation[static_cast<size_t>(bone)] * rest_direction(bone);
    return std::acos(std::clamp(d.y(), -1.0, 1.0)) * 180.0 / M_PI;
  };
  EXPECT_LT(tilt_deg(HumanoidBone::kSpine), 5.0);
  EXPECT_LT(tilt_deg(HumanoidBone::kNeck), 5.0);
  EXPECT_LT(180.0 - tilt_deg(HumanoidBone::kLeftUpperLeg), 5.0);  // the legs hang down
  // The head looks 40° down.
  const Vector3d gaze =
      h.global_rotation[static_cast<size_t>(HumanoidBone::kHead)] * Vector3d::UnitZ();
  EXPECT_NEAR(std::asin(-gaze.y()) * 180.0 / M_PI, 40.0, 1e-6);

  // Without down: the head is taken as upright, so the body leans back by its pitch.
  const HumanoidPose guessed = solve_humanoid(pose, avatar_from_camera(device_from_cam));
  const Vector3d spine = guessed.global_rotation[static_cast<size_t>(HumanoidBone::kSpine)] *
                         rest_direction(HumanoidBone::kSpine);
  EXPECT_NEAR(std::acos(spine.y()) * 180.0 / M_PI, 40.0, 1.0);

  // A level headset: the same axes as without an IMU.
  const Eigen::Matrix3d level = avatar_from_device_pitched(0.0);
  EXPECT_NEAR(
      (gravity_aligned_avatar_from_camera(
           device_from_cam.transpose() * (level.inverse() * -Vector3d::UnitY()), device_from_cam) -
       avatar_from_camera(device_from_cam))
          .norm(),
      0.0, 1e-9);
  // Looking straight down, the avatar still faces where the head's top points.
  const Eigen::Matrix3d straight_down = avatar_from_device_pitched(M_PI / 2);
  const Eigen::Matrix3d a = gravity_aligned_avatar_from_camera(
      device_from_cam.transpose() * (straight_down.inverse() * -Vector3d::UnitY()),
      device_from_cam);
  EXPECT_NEAR((a * device_from_cam.transpose() * -Vector3d::UnitY() - Vector3d::UnitZ()).norm(),
              0.0, 1e-9);
}

TEST(Humanoid, TheCameraFrameBecomesUnityAxes) {
  // Straight down the 45°-pitched camera's image-down axis is partly down, partly backward;
  // its optical axis is forward and down.
  const Eigen::Matrix3d a = avatar_from_camera(pitched_camera());
  const Vector3d forward_down = a * Vector3d::UnitZ();
  EXPECT_GT(forward_down.z(), 0.7);
  EXPECT_LT(forward_down.y(), -0.7);
  EXPECT_NEAR((a * Vector3d::UnitX() - Vector3d::UnitX()).norm(), 0.0, 1e-12)
      << "camera right is the avatar's right (+x)";
}

}  // namespace
}  // namespace ego3dpose::publish
