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
// axes; see avatar_from_camera() for the usual one. `head` (optional): the head bone's global
// rotation (the headset's orientation in avatar axes, head_in_avatar()); without it the head
// looks where the avatar faces.
HumanoidPose solve_humanoid(const PoseFrame& pose, const Eigen::Matrix3d& avatar_from_camera,
                            const Eigen::Quaterniond* head = nullptr);

// OpenCV camera axes → Unity avatar axes for a camera whose orientation on the head is
// `device_from_camera` (the rig's T_device_from_cam rotation; device axes are OpenCV-like:
// x right, y down, z forward): y flips to up.
Eigen::Matrix3d avatar_from_camera(const Eigen::Matrix3d& device_from_camera);

// With the headset's IMU: camera axes → avatar axes with the avatar upright whatever the head
// does. Up is against `down_in_camera`; forward is the device's forward (its z axis) made level,
// so the avatar's yaw follows the head's (looking straight down, the device's up made level
// stands in for it). Equal to avatar_from_camera() when the device is level.
Eigen::Matrix3d gravity_aligned_avatar_from_camera(const Eigen::Vector3d& down_in_camera,
                                                   const Eigen::Matrix3d& device_from_camera);
// The headset's orientation in those avatar axes: the head bone's global rotation (pitch and
// roll of the head; its yaw is the avatar's).
Eigen::Quaterniond head_in_avatar(const Eigen::Matrix3d& avatar_from_camera,
                                  const Eigen::Matrix3d& device_from_camera);

}  // namespace ego3dpose::publish
