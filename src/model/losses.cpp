#include <cmath>
#include <sstream>
#include <stdexcept>

#include <torch/nn/functional/distance.h>
#include <torch/nn/functional/loss.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/nn/losses.hpp>

namespace ego3dpose::model {
namespace {

namespace F = torch::nn::functional;

std::string shape_of(const torch::Tensor& t) {
  if (!t.defined()) return "undefined";
  std::ostringstream out;
  out << t.sizes();
  return out.str();
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("loss: " + what);
}

void require_defined(const torch::Tensor& t, const char* name, const char* needed_by) {
  require(t.defined(),
          std::string(name) + " is needed by the " + needed_by + " term but is undefined");
}

void require_same_shape(const torch::Tensor& a, const torch::Tensor& b, const char* what) {
  require(a.defined() && b.defined() && a.sizes() == b.sizes(),
          std::string(what) + ": shapes differ (" + shape_of(a) + " vs " + shape_of(b) + ")");
}

// Splits a stereo stack (B, 2·C, H, W) into its left and right (B, C, H, W) halves.
std::vector<torch::Tensor> split_views(const torch::Tensor& stack, const char* what) {
  require(stack.dim() == 4 && stack.size(1) % 2 == 0,
          std::string(what) + " must be a stereo stack (B, 2·C, H, W), got " + shape_of(stack));
  return stack.chunk(2, 1);
}

// (B, 2, L) → the left and right (B, L).
std::vector<torch::Tensor> split_lengths(const torch::Tensor& lengths) {
  require(lengths.dim() == 3 && lengths.size(1) == 2,
          "pixel_lengths must be (B, 2, L), got " + shape_of(lengths));
  return {lengths.select(1, 0), lengths.select(1, 1)};
}

void add(LossTerms& out, std::string name, torch::Tensor value) {
  out.total = out.total.defined() ? out.total + value : value;
  out.terms.push_back({std::move(name), std::move(value)});
}

}  // namespace

void LossWeights::load(ConfigReader& reader) {
  const auto read = [&reader](const char* key, double& value) {
    reader.get(key, value);
    reader.check(std::isfinite(value), key, "must be a finite number");
  };
  read("mpjpe", mpjpe);
  read("cos_sim", cos_sim);
  read("heatmap_rec", heatmap_rec);
  read("rot_heatmap_rec", rot_heatmap_rec);
  read("rot", rot);
  read("heatmap", heatmap);
  read("rot_heatmap", rot_heatmap);
  read("heatmap_foreground", heatmap_foreground);
  read("segmentation", segmentation);
  reader.check(heatmap_foreground >= 0, "heatmap_foreground", "must not be negative");
}

bool LossTerms::has(const std::string& name) const {
  for (const LossTerm& term : terms) {
    if (term.name == name) return true;
  }
  return false;
}

const torch::Tensor& LossTerms::at(const std::string& name) const {
  std::string present;
  for (const LossTerm& term : terms) {
    if (term.name == name) return term.value;
    present += (present.empty() ? "" : ", ") + term.name;
  }
  throw std::out_of_range("loss term '" + name + "' not computed (present: " + present + ")");
}

torch::Tensor mpjpe(const torch::Tensor& pred, const torch::Tensor& gt) {
  require_same_shape(pred, gt, "mpjpe");
  require(pred.dim() == 3 && pred.size(2) == 3, "mpjpe needs (B, J, 3), got " + shape_of(pred));
  return (pred - gt).norm(2, -1).mean();
}

torch::Tensor bone_cosine_sum(const torch::Tensor& pred, const torch::Tensor& gt,
                              const std::vector<int>& parents) {
  require_same_shape(pred, gt, "bone cosine");
  require(
      pred.dim() == 3 && pred.size(2) == 3 && pred.size(1) == static_cast<int64_t>(parents.size()),
      "bone cosine needs (B, " + std::to_string(parents.size()) + ", 3), got " + shape_of(pred));
  std::vector<int64_t> child;
  std::vector<int64_t> parent;
  for (size_t j = 0; j < parents.size(); ++j) {
    if (parents[j] == static_cast<int>(j)) continue;  // a root has no bone
    require(parents[j] >= 0 && parents[j] < static_cast<int>(parents.size()),
            "bone cosine: parent of joint " + std::to_string(j) + " is out of range");
    child.push_back(static_cast<int64_t>(j));
    parent.push_back(parents[j]);
  }
  require(!child.empty(), "bone cosine: the skeleton has no bones");
  const auto options = torch::TensorOptions().dtype(torch::kLong).device(pred.device());
  const torch::Tensor c = torch::tensor(child, options);
  const torch::Tensor p = torch::tensor(parent, options);
  const torch::Tensor pred_bones = pred.index_select(1, c) - pred.index_select(1, p);
  const torch::Tensor gt_bones = gt.index_select(1, c) - gt.index_select(1, p);
  return F::cosine_similarity(pred_bones, gt_bones,
                              F::CosineSimilarityFuncOptions().dim(-1).eps(1e-8))
      .sum(1)
      .mean();
}

torch::Tensor tile_pixel_lengths(const torch::Tensor& pixel_lengths, int64_t channels) {
  require(pixel_lengths.dim() == 2 && pixel_lengths.size(1) > 0 &&
              channels % pixel_lengths.size(1) == 0,
          "pixel lengths " + shape_of(pixel_lengths) + " do not tile to " +
              std::to_string(channels) + " channels");
  const int64_t groups = channels / pixel_lengths.size(1);
  return pixel_lengths.repeat({1, groups}).view({pixel_lengths.size(0), channels, 1, 1});
}

torch::Tensor heatmap_mse(const torch::Tensor& pred, const torch::Tensor& target,
                          double foreground_weight) {
  if (foreground_weight == 0.0) return F::mse_loss(pred, target);
  const torch::Tensor foreground = (target.detach().abs() > 1e-6).to(pred.scalar_type());
  return ((1.0 + foreground_weight * foreground) * (pred - target).square()).mean();
}

torch::Tensor length_normalised_mse(const torch::Tensor& pred, const torch::Tensor& target,
                                    const torch::Tensor& pixel_lengths, double foreground_weight) {
  require_same_shape(pred, target, "length-normalised MSE");
  require(pred.dim() == 4, "length-normalised MSE needs (B, C, H, W), got " + shape_of(pred));
  require(pixel_lengths.dim() == 2 && pixel_lengths.size(0) == pred.size(0),
          "pixel lengths " + shape_of(pixel_lengths) + " do not match maps " + shape_of(pred));
  // GT lengths carry no gradient; √ℓ ≥ 1 since ℓ = ‖Δ2D‖ + 1.
  const torch::Tensor root = tile_pixel_lengths(pixel_lengths.detach(), pred.size(1)).sqrt();
  return heatmap_mse(pred / root, target / root, foreground_weight);
}

namespace {

// `weight`·heatmap_mse per view of two stereo stacks: terms `name`_left and `name`_right.
LossTerms per_view_mse(const torch::Tensor& pred, const torch::Tensor& gt, const std::string& name,
                       double weight, double foreground_weight, const std::string& what) {
  require_same_shape(pred, gt, (what + " loss").c_str());
  const auto p = split_views(pred, ("predicted " + what).c_str());
  const auto g = split_views(gt, what.c_str());
  LossTerms out;
  add(out, name + "_left", weight * heatmap_mse(p[0], g[0], foreground_weight));
  add(out, name + "_right", weight * heatmap_mse(p[1], g[1], foreground_weight));
  return out;
}

}  // namespace

LossTerms joint_heatmap_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                             const LossWeights& weights) {
  return per_view_mse(pred, gt, "heatmap", weights.heatmap, weights.heatmap_foreground,
                      "joint heatmaps");
}

LossTerms body_part_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                         const LossWeights& weights) {
  return per_view_mse(pred, gt, "body_parts", weights.segmentation, 0.0, "body-part maps");
}

LossTerms pe_heatmap_loss(const torch::Tensor& pred, const torch::Tensor& gt,
                          const torch::Tensor& pixel_lengths, const LossWeights& weights) {
  require_same_shape(pred, gt, "PE heatmap loss");
  const auto p = split_views(pred, "predicted PE heatmaps");
  const auto g = split_views(gt, "PE heatmaps");
  const auto len = split_lengths(pixel_lengths);
  LossTerms out;
  const double fw = weights.heatmap_foreground;
  add(out, "limb_heatmap_left",
      weights.rot_heatmap * length_normalised_mse(p[0], g[0], len[0], fw));
  add(out, "limb_heatmap_right",
      weights.rot_heatmap * length_normalised_mse(p[1], g[1], len[1], fw));
  return out;
}

LossTerms stage2_loss(const Stage2LossInputs& in, const std::vector<int>& parents,
                      const Stage2Terms& terms, const LossWeights& weights) {
  LossTerms out;
  add(out, "mpjpe", weights.mpjpe * mpjpe(in.pose_pred, in.pose_gt));
  add(out, "cos_sim", weights.cos_sim * bone_cosine_sum(in.pose_pred, in.pose_gt, parents));
  if (terms.joint_reconstruction) {
    require_defined(in.joint_heatmaps, "joint_heatmaps", "joint reconstruction");
    require_defined(in.joint_reconstruction, "joint_reconstruction", "joint reconstruction");
    require_same_shape(in.joint_reconstruction, in.joint_heatmaps, "joint reconstruction");
    // The reconstructor chases the stage-1 prediction; no gradient flows into that target.
    const auto rec = split_views(in.joint_reconstruction, "joint reconstruction");
    const auto target = split_views(in.joint_heatmaps.detach(), "joint heatmaps");
    add(out, "heatmap_rec_left", weights.heatmap_rec * F::mse_loss(rec[0], target[0]));
    add(out, "heatmap_rec_right", weights.heatmap_rec * F::mse_loss(rec[1], target[1]));
  }
  if (terms.pe_reconstruction) {
    require_defined(in.pe_heatmaps, "pe_heatmaps", "PE reconstruction");
    require_defined(in.pe_reconstruction, "pe_reconstruction", "PE reconstruction");
    require_defined(in.pixel_lengths, "pixel_lengths", "PE reconstruction");
    require_same_shape(in.pe_reconstruction, in.pe_heatmaps, "PE reconstruction");
    const auto rec = split_views(in.pe_reconstruction, "PE reconstruction");
    const auto target = split_views(in.pe_heatmaps.detach(), "PE heatmaps");
    const auto len = split_lengths(in.pixel_lengths);
    add(out, "limb_heatmap_rec_left",
        weights.rot_heatmap_rec * length_normalised_mse(rec[0], target[0], len[0]));
    add(out, "limb_heatmap_rec_right",
        weights.rot_heatmap_rec * length_normalised_mse(rec[1], target[1], len[1]));
  }
  if (terms.limb_orientation) {
    require_defined(in.limb_rot_pred, "limb_rot_pred", "limb orientation");
    require_defined(in.limb_rot_gt, "limb_rot_gt", "limb orientation");
    require(in.limb_rot_pred.dim() == 2,
            "limb_rot_pred must be (B, 3·L), got " + shape_of(in.limb_rot_pred));
    const torch::Tensor gt = in.limb_rot_gt.reshape({in.limb_rot_gt.size(0), -1});
    require_same_shape(in.limb_rot_pred, gt, "limb orientation");
    add(out, "rot", weights.rot * F::mse_loss(in.limb_rot_pred, gt.detach()));
  }
  return out;
}

}  // namespace ego3dpose::model
