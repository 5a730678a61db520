#pragma once
// The Ego3DPose networks in libtorch (reference §5): ResNet-18 encoder, stereo U-Net decoder,
// heatmap networks (Net_J, Net_P), the stage-2 autoencoder with the Stereo Matcher, and the
// whole two-stage model. Internal to src/model and its tests; includes torch.
//
// Thread contract: modules are thread-bound (training); a module in eval mode may run forward
// from one thread at a time.

#include <torch/torch.h>

#include <ego3dpose/model/model_config.hpp>
#include <ego3dpose/model/nn/folded.hpp>
#include <ego3dpose/model/nn/geometric_lifter.hpp>

namespace ego3dpose::model {

// --- building blocks (reference §5) ------------------------------------------------------------

// Conv2d(k4, s2, p1) → BatchNorm2d → LeakyReLU(0.2).
struct ConvBlockImpl : torch::nn::Module {
  ConvBlockImpl(int64_t in_channels, int64_t out_channels);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  FoldedConv folded;  // fold_batchnorm(); used in eval mode when set
};
TORCH_MODULE(ConvBlock);

// ConvTranspose2d(k4, s2, p1) → BatchNorm2d → LeakyReLU(0.2): doubles H and W.
struct DeconvBlockImpl : torch::nn::Module {
  DeconvBlockImpl(int64_t in_channels, int64_t out_channels);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::ConvTranspose2d deconv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  FoldedConv folded;
};
TORCH_MODULE(DeconvBlock);

// Linear → BatchNorm1d → LeakyReLU(0.2).
struct FcBlockImpl : torch::nn::Module {
  FcBlockImpl(int64_t in_features, int64_t out_features);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear fc{nullptr};
  torch::nn::BatchNorm1d bn{nullptr};
  FoldedLinear folded;
};
TORCH_MODULE(FcBlock);

// --- ResNet-18 encoder (reference §5.1) --------------------------------------------------------

// torchvision's BasicBlock; member names match torchvision's state_dict keys.
struct BasicBlockImpl : torch::nn::Module {
  BasicBlockImpl(int64_t in_channels, int64_t out_channels, int64_t stride);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};
  FoldedConv folded1, folded2, folded_downsample;
};
TORCH_MODULE(BasicBlock);

struct ResNetFeatures {
  torch::Tensor layer0;  // w × S/2: conv1's output after ReLU, before the max-pool
  torch::Tensor layer1;  // w × S/4
  torch::Tensor layer2;  // 2w × S/8
  torch::Tensor layer3;  // 4w × S/16
  torch::Tensor layer4;  // 8w × S/32
};

struct ResNet18Options {
  int64_t width = 64;   // 64 = torchvision's ResNet-18
  bool with_fc = true;  // torchvision's fc (1000 classes), kept but never run
};

// Parameter names equal torchvision's (conv1, bn1, layer1.0.conv1, …, fc), so converted
// torchvision weights load by name (checkpoint.hpp).
struct ResNet18EncoderImpl : torch::nn::Module {
  explicit ResNet18EncoderImpl(const ResNet18Options& options);
  ResNetFeatures forward(const torch::Tensor& image);
  ResNet18Options options;
  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
  torch::nn::Linear fc{nullptr};
  FoldedConv folded1;  // conv1 + bn1
};
TORCH_MODULE(ResNet18Encoder);

// --- stereo heatmap network (reference §5.2) ---------------------------------------------------

struct StereoDecoderOptions {
  std::array<int64_t, 4> in_channels{};  // stereo-concatenated layer1..layer4 widths
  std::array<int64_t, 4> lateral{};      // 1×1 lateral widths
  std::array<int64_t, 3> up{};           // conv_up1, conv_up2, conv_up3 widths
  int64_t out_channels = 0;              // 2·K: left view's K channels, then the right's
  bool batchnorm = false;                // BatchNorm after conv_up3/2/1 (HeatmapNetConfig)
};

struct StereoDecoderImpl : torch::nn::Module {
  explicit StereoDecoderImpl(const StereoDecoderOptions& options);
  torch::Tensor forward(const ResNetFeatures& left, const ResNetFeatures& right);
  StereoDecoderOptions options;
  torch::nn::Conv2d layer1_1x1{nullptr}, layer2_1x1{nullptr}, layer3_1x1{nullptr},
      layer4_1x1{nullptr};
  torch::nn::Conv2d conv_up3{nullptr}, conv_up2{nullptr}, conv_up1{nullptr};
  torch::nn::Conv2d conv_last{nullptr};
  torch::nn::BatchNorm2d bn_up3{nullptr}, bn_up2{nullptr}, bn_up1{nullptr};  // options.batchnorm
  FoldedConv folded_up3, folded_up2, folded_up1;                             // conv_upK + bn_upK
};
TORCH_MODULE(StereoDecoder);

struct HeatmapNetOptions {
  HeatmapNetConfig config;
  int64_t channels_per_view = 0;  // K
};

// ResNet-18 encoder run once per view in training (two calls: per-view BatchNorm statistics,
// §5.1), on both views as one batch in eval mode (the same function there, and a batch of two
// keeps small convolutions on oneDNN's path); then the stereo decoder.
// forward: (B,3,S,S) ×2 → (B, 2K, S/4, S/4).
struct HeatmapNetImpl : torch::nn::Module {
  explicit HeatmapNetImpl(const HeatmapNetOptions& options);
  torch::Tensor forward(const torch::Tensor& left, const torch::Tensor& right);
  HeatmapNetOptions options;
  ResNet18Encoder encoder{nullptr};
  StereoDecoder decoder{nullptr};
};
TORCH_MODULE(HeatmapNet);

// --- EgoGlass per-view network (reference §5.5) --------------------------------------------------

struct EgoGlassNetOptions {
  HeatmapNetConfig trunk;  // trunk width, keep_unused_fc, decoder_batchnorm
  EgoGlassNetConfig widths;
  int64_t heatmaps = 15;  // joint heatmaps (per view)
};

struct EgoGlassOutput {
  torch::Tensor heatmaps;  // (B, NH, S/4, S/4)
  // (B, kBodyParts, P, P), P = ModelConfig::body_part_size(); raw outputs; undefined unless
  // asked for.
  torch::Tensor body_parts;
};

// One view's U-Net with its own weights: the ResNet-18 trunk, 1×1 convrelu laterals, a decoder
// to the joint heatmaps at S/4, and the body-part branch that goes on to S/2 and S (the
// Ego3DPose version's; the UnrealEgo version has none; widths.body_part_stages may stop it
// earlier). Concatenation order [upsampled, skip].
// With trunk.keep_unused_fc the trunk's fc and the three "original size" convs the released
// code defines but never runs are kept, so the paper preset's count matches §5.7.
struct EgoGlassNetImpl : torch::nn::Module {
  explicit EgoGlassNetImpl(const EgoGlassNetOptions& options);
  // `body_parts`: also run the segmentation branch (training; the pose needs only the maps).
  EgoGlassOutput forward(const torch::Tensor& image, bool body_parts);
  EgoGlassNetOptions options;
  ResNet18Encoder encoder{nullptr};
  torch::nn::Conv2d input_1x1{nullptr}, layer0_1x1{nullptr}, layer1_1x1{nullptr},
      layer2_1x1{nullptr}, layer3_1x1{nullptr}, layer4_1x1{nullptr};
  torch::nn::Conv2d conv_up3{nullptr}, conv_up2{nullptr}, conv_up1{nullptr}, conv_last{nullptr};
  torch::nn::Conv2d conv_up0{nullptr}, conv_up_input{nullptr}, conv_body_parts{nullptr};
  // trunk.decoder_batchnorm: BatchNorm after each conv_upK, as in the stereo decoder.
  torch::nn::BatchNorm2d bn_up3{nullptr}, bn_up2{nullptr}, bn_up1{nullptr}, bn_up0{nullptr},
      bn_up_input{nullptr};
};
TORCH_MODULE(EgoGlassNet);

// --- stage-2 autoencoder (reference §5.3, §5.4) ------------------------------------------------

// convBlock ×3 → flatten → fcBlock ×3: the heatmap encoder and the Stereo Matcher's trunk.
struct HeatmapEncoderOptions {
  int64_t in_channels = 0;
  int64_t heatmap_size = 64;
  std::array<int64_t, 3> conv{};
  std::array<int64_t, 2> fc{};
  int64_t out_features = 0;
};
struct HeatmapEncoderImpl : torch::nn::Module {
  explicit HeatmapEncoderImpl(const HeatmapEncoderOptions& options);
  torch::Tensor forward(const torch::Tensor& x);
  HeatmapEncoderOptions options;
  ConvBlock conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  FcBlock fc1{nullptr}, fc2{nullptr}, fc3{nullptr};
};
TORCH_MODULE(HeatmapEncoder);

// fcBlock ×(hidden.size()) then a plain Linear.
struct MlpImpl : torch::nn::Module {
  MlpImpl(int64_t in_features, std::vector<int64_t> hidden, int64_t out_features);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::Sequential blocks{nullptr};
  torch::nn::Linear out{nullptr};
};
TORCH_MODULE(Mlp);

// Heatmap reconstructor: fcBlock ×3 → (C, S/8, S/8) → deconvBlock ×3 (the last with BN + LReLU).
struct HeatmapReconstructorOptions {
  int64_t latent = 20;
  int64_t heatmap_size = 64;
  std::array<int64_t, 3> conv{};  // mirrors the encoder's conv widths
  std::array<int64_t, 2> fc{};
  int64_t out_channels = 0;
};
struct HeatmapReconstructorImpl : torch::nn::Module {
  explicit HeatmapReconstructorImpl(const HeatmapReconstructorOptions& options);
  torch::Tensor forward(const torch::Tensor& z);
  HeatmapReconstructorOptions options;
  FcBlock fc1{nullptr}, fc2{nullptr}, fc3{nullptr};
  DeconvBlock deconv1{nullptr}, deconv2{nullptr}, deconv3{nullptr};
};
TORCH_MODULE(HeatmapReconstructor);

// The limb path: one set of weights for all limbs, limbs folded into the batch (row b·L + ℓ):
// input (B·rows, C, H, W) → (B, rows·out_per_row). The Stereo Matcher has C = 4 and rows = L;
// the HE+OD orientation decoder reuses it with C = 4L, rows = 1, out = 3L.
struct StereoMatcherOptions {
  int64_t in_channels = 4;
  int64_t heatmap_size = 64;
  int64_t rows_per_sample = 14;
  int64_t out_per_row = 3;
  std::array<int64_t, 3> conv{};
  std::array<int64_t, 2> fc{};
  int64_t latent = 10;
  int64_t mlp = 32;
};
struct StereoMatcherImpl : torch::nn::Module {
  explicit StereoMatcherImpl(const StereoMatcherOptions& options);
  torch::Tensor forward(const torch::Tensor& folded);
  StereoMatcherOptions options;
  HeatmapEncoder trunk{nullptr};
  Mlp mlp{nullptr};
};
TORCH_MODULE(StereoMatcher);

struct AutoencoderOutput {
  torch::Tensor pose;            // (B, J, 3), pelvis-relative, network units (cm)
  torch::Tensor limb_rot;        // (B, 3L) limb-major, undefined without a limb path
  torch::Tensor reconstruction;  // (B, C_in, H, W), undefined unless asked for / no encoder
  torch::Tensor latent;          // (B, latent), undefined without the heatmap encoder
};

// The stage-2 network of every variant. Inputs are the stereo heatmap stacks of stage 1:
// joint (B, 2·NH, H, W) = [L joints, R joints] and pe (B, 2·K·L, H, W), K maps per limb (the
// representation's; for trig [L cos, L sin, R cos, R sin]); pass an undefined tensor for a stack
// the variant does not use.
struct Ego3DAutoencoderImpl : torch::nn::Module {
  explicit Ego3DAutoencoderImpl(const ModelConfig& config);
  AutoencoderOutput forward(const torch::Tensor& joint, const torch::Tensor& pe, bool reconstruct);
  // The heatmap encoder's input (and the reconstructor's target layout).
  torch::Tensor encoder_input(const torch::Tensor& joint, const torch::Tensor& pe) const;
  // The matcher's input: (B·L, 4, H, W) from joint heatmaps, (B·L, 2·K, H, W) from PE maps.
  torch::Tensor fold_limbs(const torch::Tensor& joint, const torch::Tensor& pe) const;

  VariantParts parts;
  int64_t num_joints, num_heatmaps, num_limbs, pe_maps_per_limb, heatmap_size;
  torch::Tensor limb_joint_channels;  // (L·4) channel indices for b+sm
  HeatmapEncoder encoder{nullptr};
  HeatmapReconstructor reconstructor{nullptr};
  StereoMatcher matcher{nullptr};
  StereoMatcher orientation_decoder{nullptr};
  Mlp pose_decoder{nullptr};
  // Stage-2 target standardisation, (J, 3) per coordinate in network units: the pose decoder's
  // raw output is standardised, pose = raw·pose_std + pose_mean. Buffers (not parameters), so
  // checkpoints carry them and no variant's architecture changes; mean 0 / std 1 until the
  // trainer sets them from the training poses (set_pose_statistics), and for checkpoints written
  // before they existed (checkpoint.cpp).
  torch::Tensor pose_mean, pose_std;
  void set_pose_statistics(const torch::Tensor& mean, const torch::Tensor& std);
  // False while they are the identity (mean 0, std 1).
  bool has_pose_statistics() const;
};
TORCH_MODULE(Ego3DAutoencoder);

// Buffer names of the standardisation above; checkpoints without them load as the identity.
inline constexpr const char* kPoseMeanBuffer = "pose_mean";
inline constexpr const char* kPoseStdBuffer = "pose_std";

// --- the whole model ---------------------------------------------------------------------------

struct Ego3DPoseOutput {
  torch::Tensor joint_heatmaps;  // (B, 2·NH, H, W) or undefined
  torch::Tensor pe_heatmaps;     // (B, 2·K·L, H, W) or undefined
  AutoencoderOutput stage2;
  // With the geometric lifter: the sub-pixel 2D joints (B, 2, NH, 2) in input pixels and peak
  // values (B, 2, NH) it lifted.
  torch::Tensor keypoints_uv, keypoint_confidence;
};

// Stage 1 (Net_J, Net_P; or one shared heatmap net with both heads' channels) + stage 2: the
// paper's autoencoder, or the geometric lifter when config.lifter.enabled.
struct Ego3DPoseNetImpl : torch::nn::Module {
  explicit Ego3DPoseNetImpl(const ModelConfig& config);
  // Stage 1 only, on the pair alone.
  void heatmaps(const torch::Tensor& left, const torch::Tensor& right, torch::Tensor& joint,
                torch::Tensor& pe);
  // EgoGlass in training: the joint maps (B, 2·NH, H, W) and the body-part maps
  // (B, 2·kBodyParts, P, P) (config.body_part_size()), both [left, right].
  void heatmaps_and_body_parts(const torch::Tensor& left, const torch::Tensor& right,
                               torch::Tensor& joint, torch::Tensor& body_parts);
  // Stage 1 as forward() runs it: mirror-averaged when config.lifter.mirror_average is on.
  void stage1(const torch::Tensor& left, const torch::Tensor& right, torch::Tensor& joint,
              torch::Tensor& pe);
  // Stage 1 on the pair and on its mirror image in one batch (config.lifter.mirror_average):
  // `joint` is the average of the pair's joint maps and the mirror image's mapped back to the
  // pair's views and joints; `mirrored` (optional) receives the mapped-back maps alone; `pe` is
  // the pair's own PE maps.
  void mirror_averaged_heatmaps(const torch::Tensor& left, const torch::Tensor& right,
                                torch::Tensor& joint, torch::Tensor& pe,
                                torch::Tensor* mirrored = nullptr);
  // The lifter's pose (B, J, 3) averaged over the keypoints and those of the pair's mirror image,
  // the second pose mirrored back (config.lifter.mirror_average). The mirror image's down is the
  // pair's reflected through the same plane; its height is the pair's.
  torch::Tensor mirror_averaged_lift(const torch::Tensor& uv, const torch::Tensor& confidence,
                                     const torch::Tensor& context = {});
  // The lifter's pose (B, J, 3) in pose units, mirror-averaged when configured: forward()'s stage
  // 2. One frame's keypoints or windows of frames (GeometricLifterImpl::features); forward() gives
  // a temporal lifter the current frame alone (a still history), PoseEstimator its real history.
  // `context`: GeometricLifterImpl::features'; forward() knows none.
  torch::Tensor lift(const torch::Tensor& uv, const torch::Tensor& confidence,
                     const torch::Tensor& context = {});
  // Switches config.lifter.mirror_average (PoseEstimatorConfig's override); on, it pairs the
  // skeleton's left and right joints once, and throws std::invalid_argument for a variant
  // without joint heatmaps or a skeleton whose joints do not pair up.
  void set_mirror_average(bool on);
  Ego3DPoseOutput forward(const torch::Tensor& left, const torch::Tensor& right,
                          bool reconstruct = false);
  // The stage-1 modules (for freezing, optimisers, and the BatchNorm quirk).
  std::vector<torch::nn::Module*> heatmap_modules();

  ModelConfig config;
  VariantParts parts;
  HeatmapNet joint_net{nullptr};          // Net_J ("heatmap_j")
  HeatmapNet pe_net{nullptr};             // Net_P ("heatmap_p")
  HeatmapNet shared_net{nullptr};         // both heads' channels ("heatmap_shared", lite)
  EgoGlassNet left_net{nullptr};          // EgoGlass, per view ("heatmap_left")
  EgoGlassNet right_net{nullptr};         // ("heatmap_right")
  Ego3DAutoencoder autoencoder{nullptr};  // the paper's stage 2; null with the lifter
  GeometricLifter lifter{nullptr};        // config.lifter.enabled
  // With mirror averaging: mirrored_heatmap_order and mirrored_joint_order of the skeleton.
  std::vector<int64_t> mirrored_heatmaps, mirrored_joints;
};
TORCH_MODULE(Ego3DPoseNet);

// For each heatmap joint (Skeleton::heatmap_joints() order), the heatmap index of its left/right
// partner (itself for a centre joint): names ending in _l and _r pair up. Throws
// std::invalid_argument naming a joint without a partner.
std::vector<int64_t> mirrored_heatmap_order(const Skeleton& skeleton);
// The same over all joints (index_of order), throwing std::out_of_range for a missing partner.
std::vector<int64_t> mirrored_joint_order(const Skeleton& skeleton);

// Keypoints (B, 2, NH, 2) and peak values (B, 2, NH) of the pair's mirror image, read from the
// pair's: its first view is the right one flipped (u → S − 1 − u), its second the left, each
// joint taken from its partner (`heatmap_order`: mirrored_heatmap_order).
void mirror_keypoints(const torch::Tensor& uv, const torch::Tensor& confidence,
                      const std::vector<int64_t>& heatmap_order, int64_t image_size,
                      torch::Tensor& mirrored_uv, torch::Tensor& mirrored_confidence);
// A pelvis-relative pose (B, J, 3) of the mirror image, in the left camera's axes, mapped to the
// pair's: each joint from its partner (`joint_order`: mirrored_joint_order), reflected through
// the plane that bisects the baseline (normal along `right_origin`, the right camera's centre).
// Its own inverse.
torch::Tensor mirror_pose(const torch::Tensor& pose, const std::vector<int64_t>& joint_order,
                          const torch::Tensor& right_origin);

// Reference §5.6: decoder-only Kaiming init for heatmap nets (the backbone keeps torchvision's
// initialisation, i.e. ImageNet weights when loaded), whole-network init for the autoencoder.
void init_heatmap_decoder(torch::nn::Module& decoder);
void init_autoencoder(torch::nn::Module& autoencoder);

// Inference form: folds every eval-mode BatchNorm into the convolution or linear layer before it
// (folded.hpp), prepacks the largest convolution weights for oneDNN (prepack_for_onednn), and the
// modules' forwards use the folded layers while in eval mode. For a model
// that is not trained further (PoseEstimator, benchmarks): a later change of the weights is not
// seen by the folded copies, and train() goes back to the unfolded layers. Results equal the
// unfolded forward's to float rounding (tests/model/test_folded.cpp). Call after to() and
// to_channels_last().
void fold_batchnorm(torch::nn::Module& root);

// Converts 4-d parameters and buffers to channels-last (NHWC) memory: oneDNN's fast layout on
// CPU. Inputs should then be channels-last too. Values and results are unchanged.
void to_channels_last(torch::nn::Module& module);
// Inference on CPU: flush denormals to zero (randomly initialised and lightly trained nets
// produce denormals that slow x86 arithmetic many-fold). Process-wide setting.
void set_inference_float_mode();

// Σ numel of parameters (no buffers).
int64_t count_parameters(const torch::nn::Module& module);

}  // namespace ego3dpose::model
