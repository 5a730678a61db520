// The joints → humanoid bone rotations solver: rest in, rest out; the rotations, applied to the
// rest skeleton, point every bone where the estimate does.
#include <random>

#include <gtest/gtest.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/publish/humanoid.hpp>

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

std::vector<std::pair<std::string, Vector3d>> t_pose() {
  return {{"head", {0, 0.75, 0}},          {"neck_01", {0, 0.55, 0}},
          {"upperarm_l", {-0.18, 0.5, 0}}, {"upperarm_r", {0.18, 0.5, 0}},
          {"lowerarm_l", {-0.46, 0.5, 0}}, {"lowerarm_r", {0.46, 0.5, 0}},
          {"hand_l", {-0.72, 0.5, 0}},     {"hand_r", {0.72, 0.5, 0}},
          {"thigh_l", {-0.1, 0, 0}},       {"thigh_r", {0.1, 0, 0}},
          {"calf_l", {-0.1, -0.45, 0}},    {"calf_r", {0.1, -0.45, 0}},
          {"foot_l", {-0.1, -0.88, 0}},    {"foot_r", {0.1, -0.88, 0}},
          {"ball_l", {-0.1, -0.93, 0.14}}, {"ball_r", {0.1, -0.93, 0.14}}};
}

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
