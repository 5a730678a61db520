#pragma once
// What the lifter may know besides the images (issue 35, docs/model.md "Gravity and height"):
// which way is down in the left camera's frame (from the headset's IMU, or from a dataset's
// camera poses) and the wearer's standing height. Torch-free.
//
// Thread contract: free functions without shared state.

#include <random>
#include <vector>

#include <Eigen/Geometry>

namespace ego3dpose {

// Unit "down" vector in a camera's frame, from the camera's orientation in a world whose z axis
// points up (our datasets' and the simulator's world).
Eigen::Vector3f down_in_camera(const Eigen::Matrix3d& R_world_from_cam);

// `down` tilted by a random angle about a random axis at right angles to it: the error of an
// attitude filter, whose tilt error has no preferred direction. Each of the two tangent
// components is Gaussian with standard deviation rms_deg/√2, so the tilt's RMS is rms_deg.
Eigen::Vector3f tilted_down(const Eigen::Vector3f& down, double rms_deg, std::mt19937_64& rng);

// A person's standing height (m) from the leg bones of one pose of the UnrealEgo skeleton
// (pose_local_m: 16×3, pelvis-relative, reference §1.1 order): hip–knee and knee–ankle, both
// legs' mean, over the share of the height they make in the simulator's body proportions
// (sim::default_bone_lengths). Rigid bones only, so every pose of one person gives the same
// value (the pelvis–neck distance shrinks when the back bends). The lifter learns from this, not
// from the rendered subject's height, so that any pose tells it; serving, the wearer's stated
// height stands in for it (training adds noise for the difference).
double stature_from_pose(const std::vector<float>& pose_local_m);
inline constexpr double kLegShareOfStature = (0.41 + 0.40) / 1.75;

}  // namespace ego3dpose
