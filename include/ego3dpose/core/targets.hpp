#pragma once
// Training targets from one view's 2D and 3D joints (reference §4.3, §4.4, §2.4): joint heatmaps,
// perspective-embedding (PE) limb maps, pixel lengths, limb angles and limb orientations.
//
// Plain C++ on float buffers (no libtorch), so the data loader's worker threads build targets and
// the model only wraps them into tensors.
// Thread contract: free functions without shared state; safe from any thread.

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/core/skeleton.hpp>

namespace ego3dpose::targets {

inline constexpr int kHeatmapSize = 64;

enum class ThetaSource {
  kPerView,     // θ from each view's own 3D joints (the paper's idea; our default)
  kLeftForBoth  // the released code: the left view's θ for both views (reference §10.1)
};

// What a PE map's pixel holds on the limb's blurred line R (the paper's Table 5). `kTrig` is the
// paper's Perspective Embedding Heatmap and the released model's; the others are its ablations.
enum class PeRepresentation {
  kTrig,   // "trig": two maps per limb, R·cos θ and R·sin θ (reference §4.4 step 6)
  kLine,   // "line": R alone, no perspective information
  kAngle,  // "angle": R·θ, the raw limb-view angle
  kDepth,  // "depth": R weighted along the limb by the endpoints' camera depth in metres
};
// Maps per limb and view: 2 for kTrig, 1 for the others.
int pe_maps_per_limb(PeRepresentation representation);
std::string to_string(PeRepresentation representation);
// Throws std::invalid_argument naming the unknown value and the valid ones.
PeRepresentation pe_representation_from_string(std::string_view name);

struct TargetOptions {
  int heatmap_size = kHeatmapSize;
  // Side of the square image the 2D joints are given in (1024 for UnrealEgo's pts2d, 256 for
  // the preprocessed input); 2D joints are divided by image_size / heatmap_size.
  int image_size = 1024;
  double pe_amplitude = 2.0;                         // the loader's ×2 (reference §4.4 step 6)
  ThetaSource theta_source = ThetaSource::kPerView;  // used by make_stereo_targets
  PeRepresentation pe_representation = PeRepresentation::kTrig;
  // Joint heatmaps centred on the joint's exact position instead of its heatmap cell (not in the
  // reference, which snaps to ⌊p / stride⌋: up to a whole cell, 4 input pixels, of target error
  // that a keypoint read from the maps inherits). See joint_heatmaps.
  bool subpixel_joints = false;
};

// One view's targets. Maps are row-major [channel][row][col].
struct ViewTargets {
  std::vector<float> joint_heatmaps;  // [heatmap_joints][H][W], peak 1 (reference §4.3)
  // [pe_maps_per_limb·limbs][H][W], one group of limbs per map kind: for kTrig the cos maps of
  // every limb, then the sin maps.
  std::vector<float> pe_maps;
  // [limbs]: ‖Δ2D‖ in heatmap pixels + 1, the loss's length normaliser; for kDepth multiplied
  // by the limb's mean depth in metres and kept ≥ 1 (reference §4.4).
  std::vector<float> pixel_lengths;
  std::vector<float> limb_theta;  // [limbs]: the θ used for the PE maps (radians)
};

// Joint heatmaps for skeleton.heatmap_joints(): a single pixel at ⌊p / stride⌋ blurred with
// σ = 1 and normalised to peak 1. A joint within 4 px (the kernel radius) outside the map still
// shows its tail; one farther off, or non-finite, gives an all-zero channel.
//
// With options.subpixel_joints, each cell holds exp(−d²/2) of its distance d (in cells) to the
// joint's continuous heatmap position (p + ½) / stride − ½ (input pixel centres at integer p,
// cell i covering input pixels [stride·i, stride·(i+1)), as heatmap_keypoints reads them back),
// out to the same 4-cell radius. A joint at a cell centre gives exactly the quantised map.
std::vector<float> joint_heatmaps(const Skeleton& skeleton,
                                  const std::vector<Eigen::Vector2d>& pts2d,
                                  const TargetOptions& options = {});

// Per-limb angle θ = atan2(Δz, ‖(Δx, Δy)‖), Δ = parent − child, from camera-frame 3D joints.
std::vector<float> limb_theta(const Skeleton& skeleton, const std::vector<Eigen::Vector3d>& pts3d);

// Pixel lengths and the raw blurred line map per limb (no ×2, no cos/sin): the reprocessing
// step of reference §4.4 steps 1–4. `raw_maps` is [limbs][H][W]. A limb with a non-finite 2D
// endpoint gets an empty map and pixel length 1.
//
// `endpoint_weights`, when given ([limbs] of (parent, child)), scales each line pixel before the
// blur by the weight interpolated linearly between the endpoints (the depth representation), and
// the blur then reflects at the border as the reference's depth maps do.
void limb_line_maps(const Skeleton& skeleton, const std::vector<Eigen::Vector2d>& pts2d,
                    const TargetOptions& options, std::vector<float>& pixel_lengths,
                    std::vector<float>& raw_maps,
                    const std::vector<std::array<double, 2>>* endpoint_weights = nullptr);

// All targets of one view. `theta` overrides the view's own θ (for ThetaSource::kLeftForBoth);
// pass nullptr to compute it from `pts3d`.
ViewTargets make_view_targets(const Skeleton& skeleton, const std::vector<Eigen::Vector2d>& pts2d,
                              const std::vector<Eigen::Vector3d>& pts3d,
                              const TargetOptions& options = {},
                              const std::vector<float>* theta = nullptr);

// Both views' targets (index 0 = left, 1 = right); `options.theta_source` picks whose θ the right
// view's PE maps use.
std::array<ViewTargets, 2> make_stereo_targets(
    const Skeleton& skeleton, const std::array<std::vector<Eigen::Vector2d>, 2>& pts2d,
    const std::array<std::vector<Eigen::Vector3d>, 2>& pts3d, const TargetOptions& options = {});

// Unit parent→child direction per limb ([limbs][3]) from a pose; the Stereo Matcher's target
// (reference §2.4, gt_local_rot[2:]). A zero-length limb gives (0, 0, 0).
std::vector<float> limb_orientations(const Skeleton& skeleton,
                                     const std::vector<Eigen::Vector3d>& pose);

// EgoGlass's body-part segmentation targets (reference §1.4, §6 "EgoGlass"): per pseudo-limb, a
// chain of joints (left arm, right arm, left leg, right leg), and a binary mask of the thick
// lines along its bones.
//
inline constexpr int kBodyParts = 4;
// The kBodyParts chains of the joint set, each a list of joint indices from the torso outwards;
// throws std::invalid_argument for a joint set that has none.
std::vector<std::vector<int>> body_part_chains(const Skeleton& skeleton);
// [chains][size][size], 1 where a pixel centre lies within thickness_px / 2 of a bone of the
// chain, else 0: OpenCV's thick 8-connected line with round caps, which the reference draws at
// 30 px on its 256-px masks. Endpoints are truncated to whole pixels first, as the reference's
// int() does. A bone with a non-finite endpoint draws nothing.
std::vector<float> body_part_masks(const Skeleton& skeleton,
                                   const std::vector<Eigen::Vector2d>& pts2d, int size,
                                   double thickness_px);
// The reference's line thickness on a 256-px input, scaled to `size`.
double body_part_thickness_px(int size);

// Zingl's anti-aliased line (scikit-image line_aa semantics, reference §4.4 step 3).
struct LinePixel {
  int x = 0;
  int y = 0;
  double value = 0.0;
};
std::vector<LinePixel> line_aa(int x0, int y0, int x1, int y1);

// Separable Gaussian, σ = 1, truncate 4σ (9 taps), in place on an H×W map.
enum class BorderMode { kConstantZero, kReflect };
void gaussian_blur_sigma1(std::vector<float>& map, int height, int width, BorderMode border,
                          size_t offset = 0);

}  // namespace ego3dpose::targets
