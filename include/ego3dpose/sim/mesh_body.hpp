#pragma once
// A human-looking body: a skinned mesh (sim/gltf.hpp) posed by our retargeted joints with linear
// blend skinning, so the synthetic views can show a body instead of capsules.
//
// Our poses are joint positions (and the head's orientation), not bone rotations, so each body
// segment's rotation is derived from them: the pelvis and the chest from their bone and the line
// across the hips or shoulders, the head from BodyPose::R_world_head, and every limb bone as the
// smallest rotation that turns its parent's frame onto the bone (its twist is its parent's). Each
// segment is also stretched along its bone to the subject's bone length and across it by the
// subject's girth, so one mesh serves every height and build; a joint's two segments meet at the
// joint's posed position, and the rest pose gives back the mesh as it was.
//
// Thread contract: immutable after construction; pose() is safe from several threads at once.

#include <array>
#include <vector>

#include <Eigen/Geometry>

#include <ego3dpose/sim/gltf.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {

// The rigid parts the mesh is posed by; each moves with one rotation and one stretch.
enum MeshSegment : int {
  kSegPelvis,
  kSegChest,
  kSegNeck,
  kSegHead,
  kSegUpperarmL,
  kSegUpperarmR,
  kSegLowerarmL,
  kSegLowerarmR,
  kSegHandL,
  kSegHandR,
  kSegThighL,
  kSegThighR,
  kSegCalfL,
  kSegCalfR,
  kSegFootL,
  kSegFootR,
  kSegToesL,
  kSegToesR,
  kNumMeshSegments
};

// Whether `segment`'s bone ends at body joint `joint` (its flesh surrounds the joint).
bool mesh_segment_meets_joint(int segment, int joint);

class MeshBody {
 public:
  // Throws MeshError naming the file when its skeleton lacks a joint our body needs (the
  // UnrealEgo names: pelvis, spine_03, neck_01, head, upperarm_l, ..., ball_r).
  explicit MeshBody(SkinnedMesh mesh);

  const SkinnedMesh& mesh() const { return mesh_; }
  // Our body joints where the mesh's skeleton has them at rest: posing with this gives back the
  // mesh's own rest pose (R_world_head identity: the mesh faces +x).
  const BodyPose& rest_pose() const { return rest_; }
  // The segment that carries most of each vertex's skin weight (for materials and labels).
  const std::vector<uint8_t>& vertex_segment() const { return vertex_segment_; }

  // Posed vertices (and normals, when given) in the pose's world frame. `girth` scales the body
  // across its bones (the subject's thickness).
  void pose(const BodyPose& pose, double girth, std::vector<Eigen::Vector3f>& positions,
            std::vector<Eigen::Vector3f>* normals = nullptr) const;

  // The per-segment affine maps from rest to `pose` (3×4: rotation·stretch, translation).
  std::array<Eigen::Matrix<double, 3, 4>, kNumMeshSegments> segment_transforms(const BodyPose& pose,
                                                                               double girth) const;

 private:
  SkinnedMesh mesh_;
  BodyPose rest_;
  std::vector<uint8_t> joint_segment_;   // per mesh joint
  std::vector<uint8_t> vertex_segment_;  // per vertex
};

}  // namespace ego3dpose::sim
