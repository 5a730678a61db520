#pragma once
// The training losses of Ego3DPose exactly as the released code computes them (reference §6):
// stage 1 (joint heatmaps L_JH, perspective-embedding heatmaps L_PH) and stage 2 (pose MPJPE,
// bone cosine similarity, heatmap reconstruction, limb orientation), with the UnrealEgo baseline
// and the ablation variants as subsets of the stage-2 terms.
//
// Units: the pose terms work in whatever unit the caller passes; MPJPE comes out in that unit.
// The script weights (λ_mpjpe = 0.1 against the unit-free cosine, reconstruction and orientation
// terms) were tuned with poses in CENTIMETRES, so pass centimetres to keep the reference's balance
// between terms. Heatmaps and pixel lengths are in 64-grid pixels as the targets module makes them.
//
// Stereo layouts follow the networks: a joint stack is (B, 2·K, H, W) = [left K, right K]; a PE
// stack is (B, 4·L, H, W) = [L cos, L sin, R cos, R sin]; pixel lengths are (B, 2, L) per view.
//
// Thread contract: free functions without shared state; safe from any thread.
// Internal to src/model and its tests; includes torch.

#include <string>
#include <vector>

#include <torch/types.h>

namespace ego3dpose {
class ConfigReader;
}  // namespace ego3dpose

namespace ego3dpose::model {

// Loss weights; defaults are the released training scripts' values (reference §6, §7).
struct LossWeights {
  double mpjpe = 0.1;  // λ_mpjpe
  // The cosine term's effective weight, applied alone: the reference's λ_cos·λ_mpjpe =
  // −0.01·0.1 (§6). Not scaled by `mpjpe`, which changes with the pose unit (λ_mpjpe = 10 on
  // metres) while the cosine term is unit-free.
  double cos_sim = -0.001;
  double heatmap_rec = 0.001;      // joint-heatmap reconstruction, per view
  double rot_heatmap_rec = 0.001;  // PE-heatmap reconstruction, per view
  double rot = 1.0;                // limb orientation (the paper's L_Trans)
  double heatmap = 1.0;            // stage-1 L_JH, per view
  double rot_heatmap = 1.0;        // stage-1 L_PH, per view
  // Not in the reference (0 = its plain MSE). w > 0 weights the pixels where a stage-1 target
  // is non-zero by 1 + w: from scratch, without ImageNet weights, plain MSE settles on all-zero
  // maps, since a joint's blob covers ~1% of the map (docs/results.md).
  double heatmap_foreground = 0.0;
  double segmentation = 1.0;  // EgoGlass's body-part masks, per view (λ_segmentation)

  // Reads the keys of the same names (all optional); each must be a finite number.
  void load(ConfigReader& reader);
};

// One weighted loss term.
struct LossTerm {
  std::string name;
  torch::Tensor value;  // scalar, already multiplied by its weight
};

// The terms of one loss evaluation, in a fixed order, and their sum.
// Names: stage 1 "heatmap_left/right", "limb_heatmap_left/right" (EgoGlass also
// "body_parts_left/right"); stage 2 "mpjpe", "cos_sim",
// "heatmap_rec_left/right", "limb_heatmap_rec_left/right", "rot". (The reference's early-restart
// heuristic watches heatmap_* and limb_heatmap_* terms but not the *_rec_* ones.)
struct LossTerms {
  std::vector<LossTerm> terms;
  torch::Tensor total;  // Σ terms

  bool has(const std::string& name) const;
  // The named term; throws std::out_of_range naming it and the terms present.
  const torch::Tensor& at(const std::string& name) const;
};

// --- building blocks ---------------------------------------------------------------------------

// Mean over batch and joints of the Euclidean joint error; (B, J, 3) each, result in their unit.
torch::Tensor mpjpe(const torch::Tensor& pred, const torch::Tensor& gt);

// mean_b Σ_bones cos(pred bone, gt bone), bone j = P_j − P_parent(j) for every joint that is not
// its own parent (the 15 non-root bones of UnrealEgo, neck←head included). PyTorch's cosine
// similarity with eps = 1e-8. `parents` has one entry per joint of the (B, J, 3) poses.
torch::Tensor bone_cosine_sum(const torch::Tensor& pred, const torch::Tensor& gt,
                              const std::vector<int>& parents);

// Pixel lengths (B, L) tiled to C = g·L channels as [ℓ_0..ℓ_L−1] repeated g times, shaped
// (B, C, 1, 1) to broadcast over a map stack.
torch::Tensor tile_pixel_lengths(const torch::Tensor& pixel_lengths, int64_t channels);

// MSE over all elements; with foreground_weight w > 0, elements where the target is non-zero
// count 1 + w times (LossWeights::heatmap_foreground).
torch::Tensor heatmap_mse(const torch::Tensor& pred, const torch::Tensor& target,
                          double foreground_weight = 0.0);

// MSE(pred/√ℓ, target/√ℓ) over all elements: each limb's squared error weighted by 1/ℓ.
// pred, target (B, g·L, H, W); pixel_lengths (B, L).
torch::Tensor length_normalised_mse(const torch::Tensor& pred, const torch::Tensor& target,
                                    const torch::Tensor& pixel_lengths,
                                    double foreground_weight = 0.0);

// --- stage 1 -----------------------------------------------------------------------------------

// L_JH: λ_heatmap·MSE per view. Stereo joint stacks (B, 2·K, H, W).
LossTerms joint_heatmap_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                             const LossWeights& weights);

// L_PH: λ_rot_heatmap·MSE(P̂/√ℓ, P/√ℓ) per view. Stereo PE stacks (B, 4·L, H, W), GT pixel
// lengths (B, 2, L).
LossTerms pe_heatmap_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                          const torch::Tensor& pixel_lengths, const LossWeights& weights);

// EgoGlass's L_seg: λ_segmentation·MSE of the raw body-part outputs against the binary masks, per
// view (reference §6: MSE, not cross-entropy). Stereo stacks (B, 2·kBodyParts, S, S).
LossTerms body_part_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                         const LossWeights& weights);

// --- stage 2 -----------------------------------------------------------------------------------

// Which stage-2 terms a variant has (pose and cosine terms always).
struct Stage2Terms {
  bool joint_reconstruction = true;  // needs a heatmap encoder (not "sm")
  bool pe_reconstruction = true;     // the encoder also sees the PE maps ("full", "b+ph")
  bool limb_orientation = true;      // a limb path ("full", "b+sm", "he+od", "sm")

  static Stage2Terms full() { return {true, true, true}; }
  // The UnrealEgo baseline: 0.1·MPJPE − 0.001·Σcos + 0.001·(rec L + rec R).
  static Stage2Terms baseline() { return {true, false, false}; }
};

struct Stage2LossInputs {
  torch::Tensor pose_pred;             // (B, J, 3), caller's unit (see the top of this file)
  torch::Tensor pose_gt;               // (B, J, 3), same unit
  torch::Tensor joint_heatmaps;        // stage-1 predictions (B, 2·K, H, W); detached here
  torch::Tensor joint_reconstruction;  // (B, 2·K, H, W)
  torch::Tensor pe_heatmaps;           // stage-1 predictions (B, 4·L, H, W); detached here
  torch::Tensor pe_reconstruction;     // (B, 4·L, H, W)
  torch::Tensor pixel_lengths;         // GROUND-TRUTH pixel lengths (B, 2, L), as the code uses
  torch::Tensor limb_rot_pred;         // (B, 3·L), limb-major, not normalised
  torch::Tensor limb_rot_gt;           // (B, L, 3) or (B, 3·L) unit parent→child directions
};

// L_pose + L_cos + L_recon (the enabled reconstruction terms) + L_rot. A term that `terms`
// enables needs its inputs defined (std::invalid_argument otherwise); the others are ignored.
LossTerms stage2_loss(const Stage2LossInputs& inputs, const std::vector<int>& parents,
                      const Stage2Terms& terms, const LossWeights& weights);

}  // namespace ego3dpose::model
