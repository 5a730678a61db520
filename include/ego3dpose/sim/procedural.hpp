#pragma once
// Procedural motion: parametric joint-angle curves on our body, so the project makes training
// data on a machine without any mocap file.
//
// Thread contract: free functions without shared state.

#include <cstdint>
#include <string>
#include <vector>

#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {

enum class ProceduralMotion {
  kWalk,
  kTurn,
  kCrouch,
  kSquat,
  kSit,
  kArmRaise,
  kReach,
  kPunch,
  kWave,
};

// "walk", "turn", "crouch", "squat", "sit", "arm_raise", "reach", "punch", "wave".
const char* procedural_motion_name(ProceduralMotion motion);
// Throws std::invalid_argument listing the known names.
ProceduralMotion procedural_motion_from_name(const std::string& name);
const std::vector<ProceduralMotion>& all_procedural_motions();

struct ProceduralOptions {
  double duration_s = 4.0;
  double fps = 30.0;
  BoneLengths lengths = default_bone_lengths();
  double ground_clearance_m = 0.03;
};

// A clip starting at the origin facing +x; amplitudes, tempo and side vary with `seed`.
MotionClip generate_procedural(ProceduralMotion motion, uint64_t seed,
                               const ProceduralOptions& options = {});

}  // namespace ego3dpose::sim
