#include <stdexcept>

#include <ego3dpose/core/skeleton.hpp>

namespace ego3dpose {

Skeleton::Skeleton(std::string name, std::vector<Joint> joints, int first_heatmap_joint,
                   int first_limb_child)
    : name_(std::move(name)), joints_(std::move(joints)) {
  for (int j = 0; j < num_joints(); ++j) {
    const int parent = joints_[static_cast<size_t>(j)].parent;
    if (parent < 0 || parent >= num_joints() || (parent >= j && j != 0)) {
      throw std::invalid_argument("skeleton '" + name_ + "': joint " + std::to_string(j) +
                                  " has parent " + std::to_string(parent) +
                                  "; parents must come before their children");
    }
  }
  for (int j = first_heatmap_joint; j < num_joints(); ++j)
    heatmap_joints_.push_back(j);
  for (int j = first_limb_child; j < num_joints(); ++j) {
    limbs_.push_back(Limb{joints_[static_cast<size_t>(j)].parent, j});
  }
}

std::vector<int> Skeleton::parents() const {
  std::vector<int> out;
  out.reserve(joints_.size());
  for (const auto& j : joints_)
    out.push_back(j.parent);
  return out;
}

std::optional<int> Skeleton::find(std::string_view joint_name) const {
  for (int j = 0; j < num_joints(); ++j) {
    if (joints_[static_cast<size_t>(j)].name == joint_name) return j;
  }
  return std::nullopt;
}

int Skeleton::index_of(std::string_view joint_name) const {
  if (auto j = find(joint_name)) return *j;
  throw std::out_of_range("skeleton '" + name_ + "' has no joint named '" +
                          std::string(joint_name) + "'");
}

std::vector<int> Skeleton::evaluated_joints() const {
  std::vector<int> out;
  for (int j = 0; j < num_joints(); ++j) {
    if (joints_[static_cast<size_t>(j)].evaluated) out.push_back(j);
  }
  return out;
}

std::vector<int> Skeleton::estimated_joints() const {
  std::vector<int> out;
  for (int j = 0; j < num_joints(); ++j) {
    if (joints_[static_cast<size_t>(j)].estimated) out.push_back(j);
  }
  return out;
}

const Skeleton& unrealego_skeleton() {
  // Thighs hang from the shoulders (upperarm), not a pelvis: the reference's "torso-side" limbs.
  static const Skeleton skeleton("unrealego",
                                 {
                                     {"head", 0, true, true},
                                     {"neck_01", 0, true, true},
                                     {"upperarm_l", 1, true, true},
                                     {"upperarm_r", 1, true, true},
                                     {"lowerarm_l", 2, true, true},
                                     {"lowerarm_r", 3, true, true},
                                     {"hand_l", 4, true, true},
                                     {"hand_r", 5, true, true},
                                     {"thigh_l", 2, true, true},
                                     {"thigh_r", 3, true, true},
                                     {"calf_l", 8, true, true},
                                     {"calf_r", 9, true, true},
                                     {"foot_l", 10, true, true},
                                     {"foot_r", 11, true, true},
                                     {"ball_l", 12, true, true},
                                     {"ball_r", 13, true, true},
                                 },
                                 /*first_heatmap_joint=*/1, /*first_limb_child=*/2);
  return skeleton;
}

const Skeleton& egocap_skeleton() {
  static const Skeleton skeleton("egocap",
                                 {
                                     {"head", 0, false, false},
                                     {"neck", 0, true, true},
                                     {"left_shoulder", 1, true, true},
                                     {"left_elbow", 2, true, true},
                                     {"left_wrist", 3, true, true},
                                     {"left_finger", 4, true, true},
                                     {"right_shoulder", 1, true, true},
                                     {"right_elbow", 6, true, true},
                                     {"right_wrist", 7, true, true},
                                     {"right_finger", 8, true, true},
                                     {"left_hip", 2, true, true},
                                     {"left_knee", 10, true, true},
                                     {"left_ankle", 11, true, true},
                                     {"left_toe", 12, true, true},
                                     {"right_hip", 6, true, true},
                                     {"right_knee", 14, true, true},
                                     {"right_ankle", 15, true, true},
                                     {"right_toe", 16, true, true},
                                 },
                                 /*first_heatmap_joint=*/1, /*first_limb_child=*/2);
  return skeleton;
}

const Skeleton& skeleton_by_name(std::string_view name) {
  if (name == "unrealego") return unrealego_skeleton();
  if (name == "egocap") return egocap_skeleton();
  throw std::invalid_argument("unknown joint set '" + std::string(name) +
                              "' (known: unrealego, egocap)");
}

}  // namespace ego3dpose
