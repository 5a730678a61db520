#include <algorithm>
#include <string>

#include <ego3dpose/sim/mesh_body.hpp>

namespace ego3dpose::sim {
namespace {

struct SegmentSpec {
  int proximal;        // body joint the segment turns about
  int distal;          // body joint at the bone's other end; −1 for end segments
  int parent;          // segment whose frame a limb's twist comes from; −1 for none
  const char* joints;  // the mesh's joints it carries, space-separated prefixes ("index_" ...)
};

// Indexed by MeshSegment. The mesh joints are the UE mannequin's (Mesh2Motion): a finger joint
// ("index_02_l") goes with its hand by its side suffix.
constexpr std::array<SegmentSpec, kNumMeshSegments> kSegments{{
    {kPelvis, kSpine, -1, "root pelvis spine_01"},
    {kSpine, kNeck, -1, "spine_02 spine_03 clavicle_l clavicle_r"},
    {kNeck, kHead, kSegChest, "neck_01"},
    {kHead, -1, -1, "head head_leaf"},
    {kUpperarmL, kLowerarmL, kSegChest, "upperarm_l"},
    {kUpperarmR, kLowerarmR, kSegChest, "upperarm_r"},
    {kLowerarmL, kHandL, kSegUpperarmL, "lowerarm_l"},
    {kLowerarmR, kHandR, kSegUpperarmR, "lowerarm_r"},
    {kHandL, -1, kSegLowerarmL, "hand_l"},
    {kHandR, -1, kSegLowerarmR, "hand_r"},
    {kThighL, kCalfL, kSegPelvis, "thigh_l"},
    {kThighR, kCalfR, kSegPelvis, "thigh_r"},
    {kCalfL, kFootL, kSegThighL, "calf_l"},
    {kCalfR, kFootR, kSegThighR, "calf_r"},
    {kFootL, kBallL, kSegCalfL, "foot_l"},
    {kFootR, kBallR, kSegCalfR, "foot_r"},
    {kBallL, -1, kSegFootL, "ball_l ball_leaf_l"},
    {kBallR, -1, kSegFootR, "ball_r ball_leaf_r"},
}};

int segment_of_joint(const std::string& name) {
  for (int s = 0; s < kNumMeshSegments; ++s) {
    std::string list = kSegments[s].joints;
    size_t start = 0;
    while (start < list.size()) {
      const size_t end = std::min(list.find(' ', start), list.size());
      if (list.compare(start, end - start, name) == 0) return s;
      start = end + 1;
    }
  }
  // Fingers and thumbs ride with their hand.
  for (const char* finger : {"thumb_", "index_", "middle_", "ring_", "pinky_"}) {
    if (name.rfind(finger, 0) == 0) {
      if (name.size() > 2 && name.compare(name.size() - 2, 2, "_l") == 0) return kSegHandL;
      if (name.size() > 2 && name.compare(name.size() - 2, 2, "_r") == 0) return kSegHandR;
    }
  }
  return -1;
}

// An orthonormal frame (columns x forward, y lateral, z along `up`) from a bone and a line
// across the body.
Eigen::Matrix3d torso_frame(const Eigen::Vector3d& up, const Eigen::Vector3d& across) {
  const Eigen::Vector3d z = up.normalized();
  const Eigen::Vector3d y = (across - across.dot(z) * z).normalized();
  Eigen::Matrix3d F;
  F.col(0) = y.cross(z);
  F.col(1) = y;
  F.col(2) = z;
  return F;
}

}  // namespace

bool mesh_segment_meets_joint(int segment, int joint) {
  const SegmentSpec& spec = kSegments.at(static_cast<size_t>(segment));
  return spec.proximal == joint || spec.distal == joint;
}

MeshBody::MeshBody(SkinnedMesh mesh) : mesh_(std::move(mesh)) {
  for (int j = 0; j < kNumBodyJoints; ++j) {
    const int k = mesh_.joint_index(body_joint_name(j));
    if (k < 0) {
      throw MeshError(mesh_.source + ": its skeleton has no joint '" + body_joint_name(j) +
                      "', which our body needs");
    }
    rest_.p_world[static_cast<size_t>(j)] = mesh_.joint_rest_positions[static_cast<size_t>(k)];
  }
  joint_segment_.resize(mesh_.joint_names.size());
  for (size_t k = 0; k < mesh_.joint_names.size(); ++k) {
    int s = segment_of_joint(mesh_.joint_names[k]);
    // A joint of no known segment moves with its nearest known ancestor.
    for (int a = mesh_.joint_parents[k]; s < 0 && a >= 0;
         a = mesh_.joint_parents[static_cast<size_t>(a)]) {
      s = segment_of_joint(mesh_.joint_names[static_cast<size_t>(a)]);
    }
    joint_segment_[k] = static_cast<uint8_t>(s < 0 ? kSegPelvis : s);
  }
  vertex_segment_.resize(mesh_.positions.size());
  for (size_t v = 0; v < mesh_.positions.size(); ++v) {
    std::array<float, kNumMeshSegments> weight{};
    for (size_t i = 0; i < 4; ++i) {
      weight[joint_segment_[mesh_.skin_joints[v][i]]] += mesh_.skin_weights[v][i];
    }
    vertex_segment_[v] =
        static_cast<uint8_t>(std::max_element(weight.begin(), weight.end()) - weight.begin());
  }
}

std::array<Eigen::Matrix<double, 3, 4>, kNumMeshSegments> MeshBody::segment_transforms(
    const BodyPose& pose, double girth) const {
  const auto& P = pose.p_world;
  const auto& R0 = rest_.p_world;
  std::array<Eigen::Matrix3d, kNumMeshSegments> rotation;
  std::array<Eigen::Matrix3d, kNumMeshSegments> stretch;  // in the rest frame
  std::array<double, kNumMeshSegments> length_ratio{};
  for (int s = 0; s < kNumMeshSegments; ++s) {
    const SegmentSpec& spec = kSegments[s];
    const size_t a = static_cast<size_t>(spec.proximal);
    if (spec.distal < 0) {
      // End segments (head, hands, toes): their parent's stretch along every axis.
      length_ratio[s] = spec.parent >= 0 ? length_ratio[static_cast<size_t>(spec.parent)] : 1.0;
      if (s == kSegHead) {
        rotation[s] = pose.R_world_head.toRotationMatrix();
        length_ratio[s] = length_ratio[kSegNeck];
      } else {
        rotation[s] = rotation[static_cast<size_t>(spec.parent)];
      }
      stretch[s] = length_ratio[s] * Eigen::Matrix3d::Identity();
      continue;
    }
    const size_t b = static_cast<size_t>(spec.distal);
    const Eigen::Vector3d rest_bone = R0[b] - R0[a];
    const Eigen::Vector3d posed_bone = P[b] - P[a];
    length_ratio[s] = posed_bone.norm() / std::max(rest_bone.norm(), 1e-9);
    if (s == kSegPelvis || s == kSegChest) {
      const int left = s == kSegPelvis ? kThighL : kUpperarmL;
      const int right = s == kSegPelvis ? kThighR : kUpperarmR;
      const Eigen::Vector3d rest_across =
          R0[static_cast<size_t>(left)] - R0[static_cast<size_t>(right)];
      const Eigen::Vector3d posed_across =
          P[static_cast<size_t>(left)] - P[static_cast<size_t>(right)];
      const Eigen::Matrix3d F_rest = torso_frame(rest_bone, rest_across);
      rotation[s] = torso_frame(posed_bone, posed_across) * F_rest.transpose();
      // Forward by the girth, across to the posed width, along the spine to its length.
      const double width_ratio = posed_across.norm() / std::max(rest_across.norm(), 1e-9);
      stretch[s] = F_rest * Eigen::Vector3d(girth, width_ratio, length_ratio[s]).asDiagonal() *
                   F_rest.transpose();
      continue;
    }
    const Eigen::Matrix3d& parent = rotation[static_cast<size_t>(spec.parent)];
    rotation[s] =
        Eigen::Quaterniond::FromTwoVectors(parent * rest_bone, posed_bone).toRotationMatrix() *
        parent;
    const Eigen::Vector3d u = rest_bone.normalized();
    stretch[s] = length_ratio[s] * u * u.transpose() +
                 girth * (Eigen::Matrix3d::Identity() - u * u.transpose());
  }
  std::array<Eigen::Matrix<double, 3, 4>, kNumMeshSegments> out;
  for (int s = 0; s < kNumMeshSegments; ++s) {
    const size_t a = static_cast<size_t>(kSegments[s].proximal);
    const Eigen::Matrix3d M = rotation[s] * stretch[s];
    out[s].leftCols<3>() = M;
    out[s].col(3) = P[a] - M * R0[a];
  }
  return out;
}

void MeshBody::pose(const BodyPose& pose, double girth, std::vector<Eigen::Vector3f>& positions,
                    std::vector<Eigen::Vector3f>* normals) const {
  const auto transforms = segment_transforms(pose, girth);
  std::array<Eigen::Matrix<float, 3, 4>, kNumMeshSegments> T;
  for (int s = 0; s < kNumMeshSegments; ++s)
    T[s] = transforms[s].cast<float>();
  const size_t n = mesh_.positions.size();
  positions.resize(n);
  if (normals) normals->resize(n);
  for (size_t v = 0; v < n; ++v) {
    Eigen::Matrix<float, 3, 4> blend = Eigen::Matrix<float, 3, 4>::Zero();
    for (size_t i = 0; i < 4; ++i) {
      const float w = mesh_.skin_weights[v][i];
      if (w != 0.0f) blend += w * T[joint_segment_[mesh_.skin_joints[v][i]]];
    }
    positions[v] = blend.leftCols<3>() * mesh_.positions[v] + blend.col(3);
    if (normals) {
      // The inverse transpose keeps normals perpendicular to stretched surfaces.
      const Eigen::Matrix3f M = blend.leftCols<3>();
      (*normals)[v] = (M.inverse().transpose() * mesh_.normals[v]).normalized();
    }
  }
}

}  // namespace ego3dpose::sim
