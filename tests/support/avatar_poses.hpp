#pragma once
// Bodies in avatar (Unity) axes for the tests of what avatars receive: x right, y up, z forward,
// pelvis at the origin, metres, joints named as UnrealEgo names them.

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::test {

// Standing upright, arms out, toes a little down.
inline std::vector<std::pair<std::string, Eigen::Vector3d>> t_pose() {
  return {{"head", {0, 0.75, 0}},          {"neck_01", {0, 0.55, 0}},
          {"upperarm_l", {-0.18, 0.5, 0}}, {"upperarm_r", {0.18, 0.5, 0}},
          {"lowerarm_l", {-0.46, 0.5, 0}}, {"lowerarm_r", {0.46, 0.5, 0}},
          {"hand_l", {-0.72, 0.5, 0}},     {"hand_r", {0.72, 0.5, 0}},
          {"thigh_l", {-0.1, 0, 0}},       {"thigh_r", {0.1, 0, 0}},
          {"calf_l", {-0.1, -0.45, 0}},    {"calf_r", {0.1, -0.45, 0}},
          {"foot_l", {-0.1, -0.88, 0}},    {"foot_r", {0.1, -0.88, 0}},
          {"ball_l", {-0.1, -0.93, 0.14}}, {"ball_r", {0.1, -0.93, 0.14}}};
}

}  // namespace ego3dpose::test
