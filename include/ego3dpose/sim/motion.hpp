#pragma once
// Source motion: a clip in its own rig, frame and units, as read from a BVH or DeepMimic file
// (or made by the procedural generator), before retargeting (retarget.hpp).
//
// Thread contract: plain values; readers are free functions without shared state.

#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace ego3dpose::sim {

// A malformed motion file; the message names the file (and line where there is one).
class MotionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SourceJoint {
  std::string name;
  int parent = -1;                                   // -1 for the root; parents come first
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // from the parent, in source units
};

// Local transforms per frame: joint j's pose in its parent's frame is
// translation(offset_j + translation[f][j]) * rotation[f][j].
struct SourceMotion {
  std::string source;  // file path or generator name, for messages
  std::vector<SourceJoint> joints;
  double frame_time_s = 1.0 / 30.0;
  std::vector<std::vector<Eigen::Quaterniond>> rotations;  // [frame][joint]
  std::vector<std::vector<Eigen::Vector3d>> translations;  // [frame][joint], source units

  size_t num_frames() const { return rotations.size(); }
  int find_joint(const std::string& name) const;  // -1 when absent
  // World (source frame) transform of every joint at a frame.
  std::vector<Eigen::Isometry3d> global_transforms(size_t frame) const;
};

// BVH: any hierarchy, per-joint channel lists in any order (rotations applied in the order
// listed, degrees), position channels on any joint, End Sites kept as joints named
// "<parent>_End". Errors name the file and line.
SourceMotion read_bvh(const std::string& path);
SourceMotion parse_bvh(const std::string& text, const std::string& source_name);

// DeepMimic motion JSON (44 numbers a frame: dt, root position, root and joint quaternions wxyz,
// knee/elbow angles about z), with joint offsets from the humanoid character file. When
// `character_path` is empty, "humanoid3d_character.txt" beside the motion file is used.
// Per-frame dt values are resampled to the first frame's rate when they vary.
SourceMotion read_deepmimic(const std::string& path, const std::string& character_path = "");

// Resamples to `fps`, playing the clip `speed` times faster (speed augmentation): rotations
// are slerped, translations interpolated linearly.
SourceMotion resample(const SourceMotion& motion, double fps, double speed = 1.0);

// Only the named joints and their ancestors (memory: mocap rigs carry fingers and twist bones).
SourceMotion keep_joints(const SourceMotion& motion, const std::vector<std::string>& names);

// Frames [begin, end) of a clip.
SourceMotion slice(const SourceMotion& motion, size_t begin, size_t end);

}  // namespace ego3dpose::sim
