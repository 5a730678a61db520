#pragma once
// Joint sets of the datasets we read and the network we run (reference §1).
//
// Thread contract: Skeleton objects are immutable after construction; the two built-in skeletons
// are function-local statics and safe to read from any thread.

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace ego3dpose {

// A bone the perspective-embedding path draws and the Stereo Matcher orients: parent -> child.
struct Limb {
  int parent = 0;
  int child = 0;
};

class Skeleton {
 public:
  struct Joint {
    std::string name;
    int parent = 0;         // the root is its own parent, as in the reference code
    bool estimated = true;  // predicted by the network
    bool evaluated = true;  // counted in MPJPE / PA-MPJPE
  };

  Skeleton(std::string name, std::vector<Joint> joints, int first_heatmap_joint,
           int first_limb_child);

  const std::string& name() const { return name_; }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  const Joint& joint(int index) const { return joints_.at(static_cast<size_t>(index)); }
  const std::vector<Joint>& joints() const { return joints_; }
  std::vector<int> parents() const;

  // Index of a joint by name, or nullopt.
  std::optional<int> find(std::string_view joint_name) const;
  // Index of a joint by name; throws std::out_of_range naming the joint and the skeleton.
  int index_of(std::string_view joint_name) const;

  // Joints that have a 2D joint heatmap (reference §1.1: all but the head).
  const std::vector<int>& heatmap_joints() const { return heatmap_joints_; }
  // Perspective-embedding limbs in channel order (reference §1.2).
  const std::vector<Limb>& limbs() const { return limbs_; }
  int num_limbs() const { return static_cast<int>(limbs_.size()); }
  // Joints counted by the metrics.
  std::vector<int> evaluated_joints() const;
  std::vector<int> estimated_joints() const;

 private:
  std::string name_;
  std::vector<Joint> joints_;
  std::vector<int> heatmap_joints_;
  std::vector<Limb> limbs_;
};

// UnrealEgo's 16 joints (reference §1.1): all estimated and evaluated, pelvis-relative.
const Skeleton& unrealego_skeleton();
// EgoCap's 18 joints (reference §1.3): the head is neither estimated nor evaluated.
const Skeleton& egocap_skeleton();
// "unrealego" or "egocap"; throws std::invalid_argument naming the unknown set.
const Skeleton& skeleton_by_name(std::string_view name);

namespace unrealego {
inline constexpr int kNumJoints = 16;
inline constexpr int kNumHeatmaps = 15;
inline constexpr int kNumLimbs = 14;
// The pelvis is the origin of the local pose; it is not one of the 16 joints.
inline constexpr std::string_view kPelvisName = "pelvis";
}  // namespace unrealego

}  // namespace ego3dpose
