#pragma once
// A volumetric body on the retargeted skeleton: capsules (spheres are zero-length capsules) with
// per-subject height, thickness, clothing and skin, and the head-mounted stereo rig it wears.
//
// Thread contract: plain values and free functions without shared state.

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {

// What a surface is made of; the renderer shades by material.
enum class Material : uint8_t { kSkin, kShirt, kTrousers, kShoes, kHair };
inline constexpr int kNumMaterials = 5;

enum class Pattern : uint8_t { kSolid, kStripes, kChecks };

struct MaterialLook {
  Eigen::Vector3f base_rgb{0.5f, 0.5f, 0.5f};    // linear-ish 0..1
  Eigen::Vector3f second_rgb{0.5f, 0.5f, 0.5f};  // pattern colour
  Pattern pattern = Pattern::kSolid;
  float pattern_period_m = 0.05f;
};

struct Capsule {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.05;
  Material material = Material::kSkin;
};

struct Subject {
  std::string id;  // "S007"
  double height_m = 1.75;
  BoneLengths lengths{};   // with per-segment variation
  double thickness = 1.0;  // limb and torso radius factor
  bool long_sleeves = true;
  bool shorts = false;
  std::array<MaterialLook, kNumMaterials> looks{};
};

struct SubjectOptions {
  double min_height_m = 1.5;
  double max_height_m = 2.0;
  double proportion_jitter = 0.05;  // per-segment relative std
  double min_thickness = 0.8;
  double max_thickness = 1.25;
};

// A random subject; the same (seed, index) gives the same subject.
Subject random_subject(uint64_t seed, int index, const SubjectOptions& options = {});

// The capsules of a pose, world frame. Indexing is stable (the same capsule per body part), so
// labels (capsule indices) mean the same part in every frame.
std::vector<Capsule> body_capsules(const Subject& subject, const BodyPose& pose);
// Body joint each capsule belongs to (its distal joint), parallel to body_capsules.
const std::vector<int>& capsule_joints();

// Mounts a rig on the head: the glasses sit in front of the eyes, driven by the head frame.
struct HeadMount {
  // The device origin (midpoint between the cameras) in the head frame (x forward, y left, z up),
  // metres for a 1.75 m person; scaled with the subject's height.
  Eigen::Vector3d device_in_head{0.13, 0.0, 0.07};
  double extra_pitch_deg = 0.0;  // added downward tilt on top of the rig file's
  // Random per-subject mounting offsets (uniform ±).
  double jitter_translation_m = 0.008;
  double jitter_rotation_deg = 3.0;
};

// T_head_from_device for a subject: the nominal mount plus its random offset.
Eigen::Isometry3d head_from_device(const HeadMount& mount, const Subject& subject, uint64_t seed);
// World pose of the head frame (origin at the head joint).
Eigen::Isometry3d world_from_head(const BodyPose& pose);

}  // namespace ego3dpose::sim
