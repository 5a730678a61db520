#include <cmath>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/publish/humanoid.hpp>

namespace ego3dpose::publish {

namespace {

using B = HumanoidBone;
using Eigen::Quaterniond;
using Eigen::Vector3d;

struct BoneInfo {
  std::string_view name;
  B parent;
  Vector3d rest;  // T-pose direction towards the child joint
};

const std::array<BoneInfo, kNumHumanoidBones>& bones() {
  static const std::array<BoneInfo, kNumHumanoidBones> table = {{
      {"Hips", B::kHips, Vector3d::UnitY()},
      {"Spine", B::kHips, Vector3d::UnitY()},
      {"Chest", B::kSpine, Vector3d::UnitY()},
      {"Neck", B::kChest, Vector3d::UnitY()},
      {"Head", B::kNeck, Vector3d::UnitY()},
      {"LeftShoulder", B::kChest, -Vector3d::UnitX()},
      {"RightShoulder", B::kChest, Vector3d::UnitX()},
      {"LeftUpperArm", B::kLeftShoulder, -Vector3d::UnitX()},
      {"RightUpperArm", B::kRightShoulder, Vector3d::UnitX()},
      {"LeftLowerArm", B::kLeftUpperArm, -Vector3d::UnitX()},
      {"RightLowerArm", B::kRightUpperArm, Vector3d::UnitX()},
      {"LeftHand", B::kLeftLowerArm, -Vector3d::UnitX()},
      {"RightHand", B::kRightLowerArm, Vector3d::UnitX()},
      {"LeftUpperLeg", B::kHips, -Vector3d::UnitY()},
      {"RightUpperLeg", B::kHips, -Vector3d::UnitY()},
      {"LeftLowerLeg", B::kLeftUpperLeg, -Vector3d::UnitY()},
      {"RightLowerLeg", B::kRightUpperLeg, -Vector3d::UnitY()},
      {"LeftFoot", B::kLeftLowerLeg, Vector3d::UnitZ()},
      {"RightFoot", B::kRightLowerLeg, Vector3d::UnitZ()},
      {"LeftToes", B::kLeftFoot, Vector3d::UnitZ()},
      {"RightToes", B::kRightFoot, Vector3d::UnitZ()},
  }};
  return table;
}

size_t at(B bone) {
  return static_cast<size_t>(bone);
}

// Joint indices of the UnrealEgo skeleton, looked up once by name.
struct Joints {
  int head, neck, upperarm[2], lowerarm[2], hand[2], thigh[2], calf[2], foot[2], ball[2];
  Joints() {
    const Skeleton& s = unrealego_skeleton();
    head = s.index_of("head");
    neck = s.index_of("neck_01");
    const char* side[2] = {"_l", "_r"};
    for (int k = 0; k < 2; ++k) {
      const std::string x = side[k];
      upperarm[k] = s.index_of("upperarm" + x);
      lowerarm[k] = s.index_of("lowerarm" + x);
      hand[k] = s.index_of("hand" + x);
      thigh[k] = s.index_of("thigh" + x);
      calf[k] = s.index_of("calf" + x);
      foot[k] = s.index_of("foot" + x);
      ball[k] = s.index_of("ball" + x);
    }
  }
};

const Joints& joints() {
  static const Joints j;
  return j;
}

}  // namespace

std::string_view bone_name(HumanoidBone bone) {
  return bones().at(at(bone)).name;
}
HumanoidBone bone_parent(HumanoidBone bone) {
  return bones().at(at(bone)).parent;
}
Eigen::Vector3d rest_direction(HumanoidBone bone) {
  return bones().at(at(bone)).rest;
}

Eigen::Matrix3d avatar_from_camera(const Eigen::Matrix3d& device_from_camera) {
  return Eigen::Vector3d(1.0, -1.0, 1.0).asDiagonal() * device_from_camera;
}

Eigen::Matrix3d gravity_aligned_avatar_from_camera(const Eigen::Vector3d& down_in_camera,
                                                   const Eigen::Matrix3d& device_from_camera) {
  const Vector3d up = -down_in_camera.normalized();
  const Eigen::Matrix3d camera_from_device = device_from_camera.transpose();
  // The device's forward (z), or its up (−y) when it looks nearly straight down or up, made level.
  Vector3d forward = camera_from_device.col(2);
  forward -= forward.dot(up) * up;
  if (forward.squaredNorm() < 1e-4) {
    forward = -camera_from_device.col(1);
    forward -= forward.dot(up) * up;
  }
  forward.normalize();
  // OpenCV camera axes are right-handed (right = down × forward); Unity's avatar axes are
  // left-handed, so the rows (right, up, forward) make a reflection, as avatar_from_camera's.
  const Vector3d right = (-up).cross(forward);
  Eigen::Matrix3d a;
  a.row(0) = right.transpose();
  a.row(1) = up.transpose();
  a.row(2) = forward.transpose();
  return a;
}

Eigen::Quaterniond head_in_avatar(const Eigen::Matrix3d& avatar_from_camera,
                                  const Eigen::Matrix3d& device_from_camera) {
  const Eigen::Matrix3d camera_from_device = device_from_camera.transpose();
  const Vector3d up = (avatar_from_camera * -camera_from_device.col(1)).normalized();
  const Vector3d forward = (avatar_from_camera * camera_from_device.col(2)).normalized();
  // In avatar components x = y × z (the rest frame: up +y, forward +z, right +x).
  Eigen::Matrix3d r;
  r.col(0) = up.cross(forward).normalized();
  r.col(1) = up;
  r.col(2) = r.col(0).cross(up);
  return Quaterniond(r).normalized();
}

HumanoidPose solve_humanoid(const PoseFrame& pose, const Eigen::Matrix3d& avatar_from_camera,
                            const Eigen::Quaterniond* head) {
  const Joints& J = joints();
  // Pelvis-relative joints in avatar axes; the pelvis is the origin.
  const auto p = [&](int joint) -> Vector3d {
    const auto i = static_cast<size_t>(joint) * 3;
    return avatar_from_camera * Vector3d(static_cast<double>(pose.joints_m[i]),
                                         static_cast<double>(pose.joints_m[i + 1]),
                                         static_cast<double>(pose.joints_m[i + 2]));
  };
  const Vector3d pelvis = Vector3d::Zero();

  HumanoidPose out;
  for (auto& q : out.local_rotation)
    q.setIdentity();
  for (auto& q : out.global_rotation)
    q.setIdentity();
  for (auto& v : out.local_position)
    v.setZero();

  // Hips: yaw and roll from the hip axis (thigh_l → thigh_r is the avatar's +x), no pitch.
  Vector3d x = p(J.thigh[1]) - p(J.thigh[0]);
  if (x.squaredNorm() > 1e-12 && x.cross(Vector3d::UnitY()).squaredNorm() > 1e-12) {
    x.normalize();
    const Vector3d z = x.cross(Vector3d::UnitY()).normalized();
    const Vector3d y = z.cross(x);
    Eigen::Matrix3d r;
    r << x, y, z;
    out.global_rotation[at(B::kHips)] = Quaterniond(r).normalized();
    out.local_rotation[at(B::kHips)] = out.global_rotation[at(B::kHips)];
  }

  // Every other bone, parents before children (the enum's order): the shortest rotation in the
  // parent's frame from the rest direction to the estimated one.
  const auto aim = [&](B bone, const Vector3d& from, const Vector3d& to) {
    const Quaterniond& parent = out.global_rotation[at(bone_parent(bone))];
    const Vector3d d = to - from;
    Quaterniond local = Quaterniond::Identity();
    if (d.squaredNorm() > 1e-12) {
      local = Quaterniond::FromTwoVectors(rest_direction(bone), parent.inverse() * d.normalized());
    }
    out.local_rotation[at(bone)] = local;
    out.global_rotation[at(bone)] = (parent * local).normalized();
  };
  const auto keep_rest = [&](B bone) {
    out.global_rotation[at(bone)] = out.global_rotation[at(bone_parent(bone))];
  };
  aim(B::kSpine, pelvis, p(J.neck));
  keep_rest(B::kChest);
  aim(B::kNeck, p(J.neck), p(J.head));
  // The head looks where the device looks: upright and forward without an IMU, its measured
  // pitch and roll with one.
  const Quaterniond head_global = head != nullptr ? *head : Quaterniond::Identity();
  out.local_rotation[at(B::kHead)] = out.global_rotation[at(B::kNeck)].inverse() * head_global;
  out.global_rotation[at(B::kHead)] = head_global;
  keep_rest(B::kLeftShoulder);
  keep_rest(B::kRightShoulder);
  const B upper_arm[2] = {B::kLeftUpperArm, B::kRightUpperArm};
  const B lower_arm[2] = {B::kLeftLowerArm, B::kRightLowerArm};
  const B hand[2] = {B::kLeftHand, B::kRightHand};
  const B upper_leg[2] = {B::kLeftUpperLeg, B::kRightUpperLeg};
  const B lower_leg[2] = {B::kLeftLowerLeg, B::kRightLowerLeg};
  const B foot[2] = {B::kLeftFoot, B::kRightFoot};
  const B toes[2] = {B::kLeftToes, B::kRightToes};
  for (int k = 0; k < 2; ++k) {
    aim(upper_arm[k], p(J.upperarm[k]), p(J.lowerarm[k]));
    aim(lower_arm[k], p(J.lowerarm[k]), p(J.hand[k]));
    keep_rest(hand[k]);
    aim(upper_leg[k], p(J.thigh[k]), p(J.calf[k]));
    aim(lower_leg[k], p(J.calf[k]), p(J.foot[k]));
    aim(foot[k], p(J.foot[k]), p(J.ball[k]));
    keep_rest(toes[k]);
  }

  // Rest offsets from the estimated lengths (each child joint along its parent's rest axis).
  const auto length = [&](int a, int b) { return (p(a) - p(b)).norm(); };
  const double spine = p(J.neck).norm();
  double leg = 0.0;
  for (int k = 0; k < 2; ++k) {
    const double thigh = length(J.thigh[k], J.calf[k]);
    const double shin = length(J.calf[k], J.foot[k]);
    leg += 0.5 * (thigh + shin);
    const double sign = k == 0 ? -1.0 : 1.0;
    out.local_position[at(upper_arm[k])] = Vector3d(sign * length(J.neck, J.upperarm[k]), 0, 0);
    out.local_position[at(lower_arm[k])] =
        Vector3d(sign * length(J.upperarm[k], J.lowerarm[k]), 0, 0);
    out.local_position[at(hand[k])] = Vector3d(sign * length(J.lowerarm[k], J.hand[k]), 0, 0);
    out.local_position[at(upper_leg[k])] =
        Vector3d(sign * 0.5 * length(J.thigh[0], J.thigh[1]), 0, 0);
    out.local_position[at(lower_leg[k])] = Vector3d(0, -thigh, 0);
    out.local_position[at(foot[k])] = Vector3d(0, -shin, 0);
    out.local_position[at(toes[k])] = Vector3d(0, 0, length(J.foot[k], J.ball[k]));
  }
  out.local_position[at(B::kHips)] = Vector3d(0, leg, 0);
  out.local_position[at(B::kChest)] = Vector3d(0, 0.5 * spine, 0);
  out.local_position[at(B::kNeck)] = Vector3d(0, 0.5 * spine, 0);
  out.local_position[at(B::kHead)] = Vector3d(0, length(J.neck, J.head), 0);
  out.local_position[at(B::kLeftShoulder)] = Vector3d(0, 0.5 * spine, 0);
  out.local_position[at(B::kRightShoulder)] = Vector3d(0, 0.5 * spine, 0);
  return out;
}

}  // namespace ego3dpose::publish
