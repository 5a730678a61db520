#pragma once
// Joint positions → humanoid bone rotations, the form avatar software reads (VMC, Unity's
// HumanBodyBones). The one place where our 16 UnrealEgo joints become bone rotations.
//
// Conventions (docs/clients.md): Unity's — left-handed, y up, z forward (the avatar faces +z),
// x to the avatar's right, metres; quaternions (x, y, z, w). Rotations are local (relative to
// the parent bone) and relative to a T-pose rest: spine and neck up (+y), arms out along ±x
// (left arm −x), legs down (−y), feet forward (+z).
//
// The estimate is in the left camera's axes. With no IMU, "up" comes from the rig: the head is
// assumed upright, so the camera→device rotation of the calibration turns camera axes into
// the avatar's. Each bone gets the shortest rotation (in its parent's frame) that takes its
// rest direction to the estimated one: 3D joints say nothing about twist about a bone, so none
// is invented. Bones with no child joint in our skeleton (hands, toes) keep their rest rotation
// relative to the parent; the head looks where the device looks.

#include <array>
#include <string_view>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <ego3dpose/core/pose_frame.hpp>

namespace ego3dpose::publish {

enum class HumanoidBone {
  kHips,
  kSpine,
  kChest,
  kNeck,
  kHead,
  kLeftShoulder,
  kRightShoulder,
  kLeftUpperArm,
  kRightUpperArm,
  kLeftLowerArm,
  kRightLowerArm,
  kLeftHand,
  kRightHand,
  kLeftUpperLeg,
  kRightUpperLeg,
  kLeftLowerLeg,
  kRightLowerLeg,
  kLeftFoot,
  kRightFoot,
  kLeftToes,
  kRightToes,
  kCount
};
inline constexpr int kNumHumanoidBones = static_cast<int>(HumanoidBone::kCount);

// Unity's HumanBodyBones name ("Hips", "LeftUpperArm", ...), as VMC sends it.
std::string_view bone_name(HumanoidBone bone);
// The parent bone (the hips are their own parent).
HumanoidBone bone_parent(HumanoidBone bone);
// Unit rest (T-pose) direction of the bone from its joint to its child, in avatar axes.
Eigen::Vector3d rest_direction(HumanoidBone bone);

struct HumanoidPose {
  // Local rotation of every bone (the hips' is relative to the avatar root).
  std::array<Eigen::Quaterniond, kNumHumanoidBones> local_rotation;
  // Global rotation of every bone in avatar space (the product along the chain).
  std::array<Eigen::Quaterniond, kNumHumanoidBones> global_rotation;
  // Local position of every bone's joint in its parent's rest frame, metres, from the
  // estimated bone lengths (the hips': above the root by the estimated leg length).
  std::array<Eigen::Vector3d, kNumHumanoidBones> local_position;
};

// Converts one estimate. `avatar_from_camera` turns the left camera's axes (OpenCV) into avatar
// axes; see avatar_from_camera() for the usual one.
HumanoidPose solve_humanoid(const PoseFrame& pose, const Eigen::Matrix3d& avatar_from_camera);

// OpenCV camera axes → Unity avatar axes for a camera whose orientation on the head is
// `device_from_camera` (the rig's T_device_from_cam rotation; device axes are OpenCV-like:
// x right, y down, z forward): y flips to up.
Eigen::Matrix3d avatar_from_camera(const Eigen::Matrix3d& device_from_camera);

}  // namespace ego3dpose::publish
