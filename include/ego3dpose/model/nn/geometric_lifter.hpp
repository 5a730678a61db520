#pragma once
// The geometric lifting path (docs/model.md "Geometric lifting"): sub-pixel 2D joints and their
// peak values from the joint heatmaps, unit rays through a per-view ray table (the rig's
// calibrated cameras, LifterGeometry), the two rays' stereo-triangulated point, and a residual
// MLP that predicts standardised pelvis-relative joints. Internal to src/model; includes torch.
//
// Thread contract: as networks.hpp (thread-bound; eval mode from one thread at a time).

#include <torch/torch.h>

#include <ego3dpose/model/lifter_geometry.hpp>
#include <ego3dpose/model/model_config.hpp>
#include <ego3dpose/model/nn/folded.hpp>

namespace ego3dpose::model {

// Joint heatmaps (B, 2·NH, H, W) → uv (B, 2, NH, 2) in input pixels of the S×S image and peak
// values (B, 2, NH). The position is the centroid of the positive part of the map in a
// (2w+1)² window around its maximum (w = `window`; 0 = the maximum's pixel centre).
void heatmap_keypoints(const torch::Tensor& joint_heatmaps, int64_t image_size, int64_t window,
                       torch::Tensor& uv, torch::Tensor& confidence);

// Midpoint triangulation of ray pairs from the origin and from `right_origin`: (…, 3) unit rays
// in one frame → (…, 3) points, depth along each ray clamped to [min_depth, max_depth] so that
// near-parallel rays give a far point instead of infinity.
torch::Tensor triangulate_midpoint(const torch::Tensor& left_rays, const torch::Tensor& right_rays,
                                   const torch::Tensor& right_origin, double min_depth = 0.05,
                                   double max_depth = 4.0);

// One MLP of the lifter: the features → Linear → BatchNorm → ReLU, residual blocks, and the
// standardised pose.
struct LifterMlpImpl : torch::nn::Module {
  LifterMlpImpl(int64_t in_features, const LifterConfig& config, int64_t outputs);
  // `training`: the lifter's mode (the first member is not a registered module of its own, so
  // its own flag does not follow the lifter's).
  torch::Tensor forward(const torch::Tensor& features, bool training);
  void fold_batchnorm();

  double dropout;
  torch::nn::Linear input{nullptr};
  torch::nn::BatchNorm1d input_bn{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::Linear output{nullptr};
  FoldedLinear folded_input;  // input + input_bn
};
TORCH_MODULE(LifterMlp);

struct GeometricLifterImpl : torch::nn::Module {
  GeometricLifterImpl(const LifterConfig& config, int64_t num_heatmaps, int64_t num_joints,
                      int64_t image_size);

  // Rays (B, 2, NH, 3) in the left camera's frame for pixels (B, 2, NH, 2).
  torch::Tensor rays(const torch::Tensor& uv) const;
  // One frame's features (B, NH · lifter_features_per_joint()).
  // `upright` (optional, (B, 3, 3)): rotates the rays and the point (upright_from_camera).
  torch::Tensor frame_features(const torch::Tensor& uv, const torch::Tensor& confidence,
                               const torch::Tensor& upright = {}) const;
  // The network's inputs (B, window() · NH · lifter_features_per_joint() + context_features()).
  // Keypoints are one frame's, uv (B, 2, NH, 2) and confidence (B, 2, NH), or windows of window()
  // frames, current frame first: (B, T, 2, NH, 2) and (B, T, 2, NH). A temporal lifter given one
  // frame reads it as a still history. `context`: (B, context_features()) rows of
  // lifter_context_row (the current frame's); undefined reads as nothing known. Every method
  // below that takes keypoints takes either form, and a context.
  torch::Tensor features(const torch::Tensor& uv, const torch::Tensor& confidence,
                         const torch::Tensor& context = {}) const;
  int64_t context_features() const { return lifter_context_features(config); }
  // Frames the lifter reads: the current one and config.history earlier ones.
  int64_t window() const { return 1 + config.history; }
  // Standardised output (B, J·3), the mean of the members'; `pose_m` turns it into metres.
  torch::Tensor forward_standardised(const torch::Tensor& uv, const torch::Tensor& confidence,
                                     const torch::Tensor& context = {});
  // Every member's standardised output (training: each member has its own loss).
  std::vector<torch::Tensor> forward_members_standardised(const torch::Tensor& uv,
                                                          const torch::Tensor& confidence,
                                                          const torch::Tensor& context = {});
  // (B, J, 3); with config.gravity_frame, rotated back from the upright frame of `context`.
  torch::Tensor pose_m(const torch::Tensor& standardised, const torch::Tensor& context = {}) const;
  // Per pose (B, 3, 3): the rotation from the left camera's frame into the upright one where
  // the context knows down (config.gravity_frame), the identity elsewhere.
  torch::Tensor upright_from_camera(const torch::Tensor& context, int64_t batch) const;
  // Pelvis-relative joints (B, J, 3) in metres, in the left camera's orientation.
  torch::Tensor forward(const torch::Tensor& uv, const torch::Tensor& confidence,
                        const torch::Tensor& context = {});

  // The inference form (networks.hpp, fold_batchnorm): every Linear + BatchNorm1d folded.
  void fold_batchnorm();

  void set_geometry(const LifterGeometry& geometry);
  LifterGeometry geometry() const;
  // Per-coordinate mean and std (J·3 each, metres) of the training poses.
  void set_pose_statistics(const std::vector<float>& mean, const std::vector<float>& std);

  LifterConfig config;
  int64_t num_heatmaps, num_joints, image_size;
  torch::Tensor ray_table;     // buffer (2, G·G, 3): per view, row-major (v, u)
  torch::Tensor right_origin;  // buffer (3)
  torch::Tensor pose_mean;     // buffer (J·3)
  torch::Tensor pose_std;      // buffer (J·3)
  // config.members independently initialised MLPs (an ensemble). The first one's layers are
  // registered as the lifter's own ("input", "blocks", …: checkpoints of one-member lifters),
  // the others as "member1", "member2", ….
  std::vector<LifterMlp> members;
};
TORCH_MODULE(GeometricLifter);

}  // namespace ego3dpose::model
