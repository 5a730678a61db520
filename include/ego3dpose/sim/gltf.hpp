#pragma once
// A skinned human mesh read from a binary glTF 2.0 file (.glb): its rest-pose triangles, skin
// weights and skeleton, in the sim world frame (z up, x forward, y to the body's left, metres).
//
// glTF's own frame is y up with the asset facing +z; every position and joint is turned into ours
// as it is read. Only what a skinned body needs is read: one skin, triangle primitives, POSITION,
// NORMAL, JOINTS_0, WEIGHTS_0 and the node hierarchy; anything the file uses beyond that
// (sparse accessors, other primitive modes, Draco compression) is an error that names it.
//
// Thread contract: plain values and a free function without shared state.

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::sim {

// A mesh file that cannot be read; the message names the file and what is wrong.
class MeshError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SkinnedMesh {
  std::string source;
  // Per vertex, rest pose.
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;
  std::vector<std::array<uint16_t, 4>> skin_joints;  // indices into joint_names
  std::vector<std::array<float, 4>> skin_weights;    // sum to 1
  // Per triangle: vertex indices and the primitive (material slot) it came from.
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<uint8_t> triangle_primitive;
  // The skin's joints: names, parents (−1 for roots within the skin) and rest positions.
  std::vector<std::string> joint_names;
  std::vector<int> joint_parents;
  std::vector<Eigen::Vector3d> joint_rest_positions;

  int joint_index(const std::string& name) const;  // −1 when absent
};

SkinnedMesh load_glb(const std::string& path);

}  // namespace ego3dpose::sim
