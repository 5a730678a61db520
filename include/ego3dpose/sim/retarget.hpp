#pragma once
// Retargeting source motion onto our body: the UnrealEgo 16 joints plus pelvis, a chest point
// and the head's orientation, in the sim world frame.
//
// Sim world frame: right-handed, metres, z up, the ground at z = 0. The head frame (BodyPose::
// R_world_head) is x forward (out of the face), y to the body's left, z up the skull.
//
// Retargeting keeps only the source's bone *directions*: each target bone is re-chained from the
// pelvis with the subject's own lengths, so bone lengths are exactly constant across a clip and
// body proportions can be changed freely (augmentation). The pelvis trajectory is scaled by the
// ratio of leg lengths so steps still fit the legs.
//
// Thread contract: plain values and free functions without shared state.

#include <array>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include <ego3dpose/sim/motion.hpp>

namespace ego3dpose::sim {

enum BodyJoint : int {
  kPelvis,
  kSpine,  // chest (spine_03); a body joint, not an UnrealEgo one
  kNeck,
  kHead,
  kUpperarmL,
  kUpperarmR,
  kLowerarmL,
  kLowerarmR,
  kHandL,
  kHandR,
  kThighL,
  kThighR,
  kCalfL,
  kCalfR,
  kFootL,
  kFootR,
  kBallL,
  kBallR,
  kNumBodyJoints
};

// Names as UnrealEgo's JSON spells them ("pelvis", "neck_01", "upperarm_l", ...; "spine_03").
const char* body_joint_name(int joint);
// Parent in the retargeting tree (pelvis → spine → neck → head; neck → arms; pelvis → legs).
int body_joint_parent(int joint);
// Left/right partner (itself for centre joints).
int body_joint_mirror(int joint);
// Body joint of each UnrealEgo joint, reference §1.1 order (16 entries).
const std::array<int, 16>& unrealego_body_joints();

using BoneLengths = std::array<double, kNumBodyJoints>;  // from the parent, metres (pelvis: 0)

// Bone lengths of an average 1.75 m adult; lengths scale linearly with standing height.
BoneLengths default_bone_lengths(double height_m = 1.75);

struct BodyPose {
  std::array<Eigen::Vector3d, kNumBodyJoints> p_world;
  Eigen::Quaterniond R_world_head = Eigen::Quaterniond::Identity();
};

struct MotionClip {
  std::string name;
  std::string source;
  std::string category;            // our motion name ("walk", "punch", ...)
  std::string unrealego_category;  // "001".."030", or "" when none applies
  double fps = 30.0;
  BoneLengths lengths{};
  std::vector<BodyPose> frames;
};

// Declarative mapping of a source rig onto the body joints (config/synth/joint_map_*.yaml).
struct JointMap {
  struct Point {
    std::string joint;                                 // source joint name
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in that joint's frame, source units
  };
  std::string name;
  std::string path;  // file it came from (for messages)
  double units_to_m = 0.01;
  char up_axis = 'y';       // source up axis: 'y' or 'z'
  int reference_frame = 0;  // a frame where the actor stands upright; -1: the rest pose
  std::array<Point, kNumBodyJoints> points;
  std::string head_joint;           // source joint whose rotation drives the head frame
  std::vector<std::string> detect;  // source joints whose presence identifies the rig

  // Rotation from source axes to sim world axes.
  Eigen::Matrix3d world_from_source() const;
  // Throws MotionError naming the map and the first missing joint.
  void check_against(const SourceMotion& motion) const;
  bool matches(const SourceMotion& motion) const;
};

// Reads a joint map (YAML). Throws ConfigError naming the file and key.
JointMap load_joint_map(const std::string& path);
// All config/synth/joint_map_*.yaml files of a folder.
std::vector<JointMap> load_joint_maps(const std::string& folder);
// The folder of the built-in joint maps and synth configs (the source tree's config/synth).
std::string default_synth_config_dir();
// The first map whose `detect` joints all exist in the clip; throws MotionError when none.
const JointMap& detect_joint_map(const SourceMotion& motion, const std::vector<JointMap>& maps);

struct RetargetOptions {
  BoneLengths lengths = default_bone_lengths();
  // Height of the balls of the feet above the ground when standing (see ground_margin).
  double ground_clearance_m = 0.03;
};

// Height of the pose's lowest point above the ground: the minimum over joints of their height
// less how deep each lies inside the body (the balls of the feet: `foot_clearance_m`). Clips
// are placed so this is 0 where the body touches the ground.
double ground_margin(const BodyPose& pose, double foot_clearance_m = 0.03);

MotionClip retarget(const SourceMotion& motion, const JointMap& map,
                    const RetargetOptions& options = {});

// Re-chains a clip with new bone lengths (proportion augmentation); directions and the scaled
// pelvis path are kept, the ground contact recomputed.
MotionClip with_lengths(const MotionClip& clip, const BoneLengths& lengths,
                        double ground_clearance_m = 0.03);
// Mirror image about the body's sagittal plane (world y → −y, left and right swapped).
MotionClip mirrored(const MotionClip& clip);
// Small smooth per-bone direction noise (std `sigma_rad`, correlated over ~0.3 s); bone lengths
// stay exact.
MotionClip with_noise(const MotionClip& clip, double sigma_rad, std::mt19937_64& rng);
// Limbs that with_limbs_of can take from another clip.
enum class Limbs { kLegs, kArms, kLeftArm, kRightArm };
// `clip` with the bone directions of `limbs` (upper and lower leg and foot, or upper arm and
// forearm) taken from `donor` at the same frame (its last frame once it runs out), turned from the
// donor's pelvis (legs) or chest (arms) axes into the clip's; the hips and shoulders stay the
// clip's, and so do all lengths. New combinations of the motions' limbs, for the lifter's
// simulated samples (pose augmentation); the ground contact is not recomputed.
MotionClip with_limbs_of(const MotionClip& clip, const MotionClip& donor, Limbs limbs);
// `clip` with the upper arm and forearm of `arms` (kArms, kLeftArm or kRightArm) following
// random smooth paths through the arm's reach instead of the motion's: keyframes every 0.35–1.2 s
// of an upper-arm direction in the chest's axes (anywhere but behind the back or through the
// chest) and an elbow bend of 0–150° towards the front, eased between. Poses that no motion of
// the library holds (issue 34: held-out motion is lost mostly in the arms); the shoulders and all
// lengths stay the clip's. Throws std::invalid_argument for kLegs.
MotionClip with_random_arms(const MotionClip& clip, Limbs arms, std::mt19937_64& rng);
// The head turned by `turn` (in the head's own axes) about the neck in every frame: other angles
// between the head-mounted cameras and the body (lifter augmentation).
MotionClip with_head_turned(const MotionClip& clip, const Eigen::Quaterniond& turn);
// Rotates the whole clip about the vertical axis through the origin and translates it.
MotionClip transformed(const MotionClip& clip, double yaw_rad, const Eigen::Vector3d& shift);

// The UnrealEgo category id ("001".."030") a motion description suggests (keyword match on
// words such as "walk", "jump", "punch", "dance"), or "" when none does.
std::string unrealego_category_for(const std::string& description);

}  // namespace ego3dpose::sim
