#pragma once
// Architecture of the Ego3DPose network: preset, ablation variant and layer widths
// (reference §5). Torch-free, so the CLI and the daemon can read and print it.
//
// Thread contract: plain values; safe to copy and read from any thread.

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/core/targets.hpp>

namespace ego3dpose {
class ConfigReader;
class Skeleton;
}  // namespace ego3dpose

namespace ego3dpose::model {

// The paper's ablations (Tables 3 and 4).
enum class Variant {
  kBaseline,    // "baseline": UnrealEgo, joint heatmaps → plain autoencoder (reference §5.4)
  kBaselinePH,  // "b+ph": joint + PE heatmaps → plain autoencoder (heatmap encoder only)
  kBaselineSM,  // "b+sm": joint heatmaps; Stereo Matcher on each limb's two joint heatmaps
  kFull,        // "full" (B+PH+SM): the released Ego3DPose model (reference §5.3)
  kHeOd,        // "he+od": heatmap encoder + one orientation decoder for all limbs at once
  kSmOnly,      // "sm": Stereo Matcher path only; the pose decoder sees only the orientations
  // "egoglass": the paper's Table 1 baseline (reference §5.5): one U-Net per view with its own
  // weights, a body-part segmentation branch, the plain autoencoder, trained end to end.
  kEgoGlass,
};

std::string to_string(Variant variant);
// Throws std::invalid_argument naming the unknown value and the valid ones.
Variant variant_from_string(std::string_view name);

// Which parts a variant builds.
struct VariantParts {
  bool joint_heatmaps = false;       // Net_J (15 joint heatmaps per view)
  bool pe_heatmaps = false;          // Net_P (14 limbs × the representation's maps per view)
  bool heatmap_encoder = false;      // full-body path → latent z (and the reconstructor)
  bool encoder_sees_pe = false;      // the heatmap encoder's input includes the PE maps
  bool stereo_matcher = false;       // per-limb path, shared weights, limbs folded into the batch
  bool matcher_on_joints = false;    // the matcher reads [L parent, L child, R parent, R child]
  bool orientation_decoder = false;  // one network for all limb orientations (HE+OD)
  // EgoGlass: a heatmap network per view (no stereo fusion before stage 2), a body-part
  // segmentation head on each, and one training stage in which the pose loss reaches them.
  bool per_view_heatmap_nets = false;
  bool body_part_segmentation = false;
  bool end_to_end = false;
};
VariantParts variant_parts(Variant variant);

// One stereo heatmap network (ResNet-18 encoder shared by both views + stereo U-Net decoder).
struct HeatmapNetConfig {
  int trunk_width = 64;        // ResNet-18 base width; 64 = torchvision's ResNet-18
  bool keep_unused_fc = true;  // keep torchvision's unused fc (for weight files and §5.7)
  // 1×1 lateral widths on the stereo-concatenated layer1..layer4 (paper: 128, 256, 516, 1024).
  std::array<int, 4> lateral = {128, 256, 516, 1024};
  // Widths of conv_up1, conv_up2, conv_up3 (paper: 512, 512, 1024).
  std::array<int, 3> up = {512, 512, 1024};
  // Not in the reference: BatchNorm after conv_up3/2/1. From scratch (no ImageNet weights) the
  // plain decoder's ReLUs die within a few hundred Adam steps — conv_up1's pre-activations end
  // at a mean of −8 with < 0.01 % above zero — and every map becomes constant (docs/results.md).
  bool decoder_batchnorm = false;
  // Not in the reference: joint heatmap targets at the joint's sub-pixel position
  // (targets::TargetOptions::subpixel_joints) instead of its 64×64 cell.
  bool subpixel_targets = false;
};

// EgoGlass's per-view U-Net (reference §5.5): a ResNet-18 trunk (HeatmapNetConfig's width and
// fc choice) with 1×1 convrelu laterals on the image and on every trunk stage, a decoder to the
// 64×64 joint heatmaps, and the body-part branch on up to the input's resolution.
struct EgoGlassNetConfig {
  int input_lateral = 64;                                // 1×1 lateral on the image
  std::array<int, 5> lateral = {64, 64, 128, 256, 512};  // on layer0 (conv1's output)..layer4
  std::array<int, 3> up = {256, 256, 512};               // conv_up1, conv_up2, conv_up3
  std::array<int, 2> segmentation_up = {256, 256};       // conv_up0 (S/2), conv_up_input (S)
  // How far the body-part branch goes past the joint heatmaps' S/4: 2 = the reference's, to the
  // input's resolution (conv_up0 at S/2, conv_up_input at S); 1 = to S/2; 0 = a head on the
  // heatmaps' features. Its masks are drawn at that resolution.
  int body_part_stages = 2;
};

// Stage-2 network (reference §5.3, §5.4).
struct AutoencoderConfig {
  std::array<int, 3> conv = {64, 128, 256};  // heatmap encoder convBlocks (k4 s2)
  std::array<int, 2> fc = {2048, 512};       // heatmap encoder fcBlocks before the latent
  int latent = 20;                           // z
  std::array<int, 3> matcher_conv = {64, 128, 256};
  std::array<int, 2> matcher_fc = {2048, 512};
  int matcher_latent = 10;
  int matcher_mlp = 32;
  int pose_hidden = 32;  // pose decoder fcBlocks
};

// Input normalisation and output units; stored in checkpoints so inference cannot disagree
// with training.
struct Normalisation {
  std::array<float, 3> image_mean = {0.485F, 0.456F, 0.406F};  // ImageNet, RGB
  std::array<float, 3> image_std = {0.229F, 0.224F, 0.225F};
  // The network's pose output is in centimetres (as the released code), so the §6 loss weights
  // keep their meaning; multiply by this to get metres.
  double pose_unit_m = 0.01;
};

// The geometric lifting path (not in the paper; docs/model.md "Geometric lifting"). Stage 2 is
// then a network on geometry instead of on heatmap stacks: each joint heatmap's sub-pixel peak and
// peak value, unprojected through the rig's calibrated cameras into unit rays, and the two rays'
// stereo-triangulated point, all in the left camera's frame; an MLP predicts standardised
// pelvis-relative joints. The paper's autoencoder is not built when it is on.
struct LifterConfig {
  bool enabled = false;
  int hidden = 512;      // width of the residual MLP
  int blocks = 2;        // residual blocks (two Linear+BN+ReLU each)
  double dropout = 0.1;  // after every hidden layer (training only)
  // Independently initialised MLPs on the same features, trained side by side (each with its
  // own loss) and averaged (an ensemble; docs/model.md "Geometric lifting").
  int members = 1;
  // Half-width (heatmap pixels) of the window around each map's maximum that the sub-pixel peak
  // is the centroid of.
  int peak_window = 2;
  int ray_grid = 65;  // samples per side of the per-view ray table over the input image
  // Test-time mirroring: stage 1 also runs on the mirror image of the pair (each image flipped
  // left-right, the views swapped), its joint maps are mapped back (flipped, views and left/right
  // joints swapped) and averaged with the pair's own before the peaks are read. For a rig that is
  // its own mirror image (docs/model.md "Mirror averaging"); twice stage 1's cost. A lifter
  // trained on such keypoints has it on in its checkpoint.
  bool mirror_average = false;
  // Temporal lifting (docs/model.md "Temporal lifting"): besides the current frame's keypoints,
  // the lifter reads those of `history` earlier frames, `history_interval_s` apart (the frame
  // interval of its training sequences). 0: one frame at a time.
  int history = 0;
  double history_interval_s = 1.0 / 15.0;
  // What the lifter may also read (docs/model.md "Gravity and height"; LifterContext): which way
  // is down in the left camera's frame (from the headset's IMU) and the wearer's standing height.
  // Each comes with a flag saying whether it is known, so one model serves with or without them.
  bool gravity_input = false;
  bool height_input = false;
  // With gravity_input: where down is known, the lifter works in an upright frame (y along down,
  // z the left camera's view made level): its keypoint features go in rotated into it and its
  // pose comes out rotated back, so a prior such as "feet below the pelvis" is the same for every
  // head pitch. Unknown down: the camera's own frame.
  bool gravity_frame = false;
};

struct ModelConfig {
  std::string preset = "paper";
  Variant variant = Variant::kFull;
  // What the PE maps hold (the paper's Table 5); only variants with PE heatmaps read it.
  targets::PeRepresentation pe_representation = targets::PeRepresentation::kTrig;
  std::string joint_set = "unrealego";
  int image_size = 256;  // square input per view; heatmaps are image_size / 4
  // One heatmap network with both heads' channels instead of separate Net_J and Net_P (lite).
  // Ignored (and read as false) by egoglass, which has one network per view.
  bool shared_heatmap_net = false;
  HeatmapNetConfig heatmap;
  EgoGlassNetConfig egoglass;  // variant egoglass only
  AutoencoderConfig autoencoder;
  LifterConfig lifter;
  Normalisation normalisation;

  // "paper" or "lite"; throws std::invalid_argument for another name.
  static ModelConfig from_preset(std::string_view name);
  static std::vector<std::string> preset_names();

  // Reads `preset` first (its values become the defaults), then any override key.
  // Throws ConfigError naming the key.
  void load(ConfigReader& reader);
  // Checks widths and sizes; throws std::invalid_argument naming the field.
  void validate() const;
  // JSON text that `load` reads back (JSON is YAML).
  std::string to_json() const;

  int heatmap_size() const { return image_size / 4; }
  // Side of EgoGlass's body-part maps and masks (egoglass.body_part_stages).
  int body_part_size() const { return heatmap_size() << egoglass.body_part_stages; }
  const Skeleton& skeleton() const;
  int num_joints() const;
  int num_heatmaps() const;  // per view
  int num_limbs() const;
  int pe_maps_per_limb() const { return targets::pe_maps_per_limb(pe_representation); }
  int num_pe_maps() const { return pe_maps_per_limb() * num_limbs(); }  // per view
};

// Inputs of the geometric lifter per heatmap joint: both views' unit rays (3 + 3), peak values
// (2) and the triangulated point (3).
constexpr int lifter_features_per_joint() {
  return 11;
}

// Inputs of the geometric lifter besides the keypoints, once per pose (not per history frame):
// down (3) and its flag with model.lifter.gravity_input, height and its flag with height_input.
constexpr int lifter_context_features(const LifterConfig& lifter) {
  return (lifter.gravity_input ? 4 : 0) + (lifter.height_input ? 2 : 0);
}

// Multiply-accumulates of the Conv, ConvTranspose and Linear layers of one forward pass for one
// stereo pair (the reference §5.8 convention: BN, activations, pooling, upsampling left out).
// `reconstruct`: with the outputs only training needs (the heatmap reconstructor, EgoGlass's
// body-part masks).
double forward_macs(const ModelConfig& config, bool reconstruct = false);
// The heatmap networks' share of it.
double stage1_macs(const ModelConfig& config);

}  // namespace ego3dpose::model
