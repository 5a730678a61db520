// The losses of reference §6 on hand-computable cases.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/nn/losses.hpp>

namespace ego3dpose::model {
namespace {

constexpr int64_t kB = 2;
constexpr int64_t kJ = 16;
constexpr int64_t kK = 15;  // joint heatmaps per view
constexpr int64_t kL = 14;  // limbs
constexpr int64_t kS = 8;   // small maps: the losses do not care about 64×64

double value(const torch::Tensor& t) {
  return t.item<double>();
}

std::vector<int> parents() {
  return unrealego_skeleton().parents();
}

torch::Tensor random_pose() {
  torch::manual_seed(7);
  return torch::randn({kB, kJ, 3}) * 30.0;
}

Stage2LossInputs full_inputs() {
  torch::manual_seed(11);
  Stage2LossInputs in;
  in.pose_gt = random_pose();
  in.pose_pred = in.pose_gt.clone();
  in.joint_heatmaps = torch::rand({kB, 2 * kK, kS, kS});
  in.joint_reconstruction = in.joint_heatmaps.clone();
  in.pe_heatmaps = torch::rand({kB, 4 * kL, kS, kS});
  in.pe_reconstruction = in.pe_heatmaps.clone();
  in.pixel_lengths = torch::rand({kB, 2, kL}) * 20.0 + 1.0;
  in.limb_rot_gt = torch::nn::functional::normalize(
      torch::randn({kB, kL, 3}), torch::nn::functional::NormalizeFuncOptions().dim(-1));
  in.limb_rot_pred = in.limb_rot_gt.reshape({kB, 3 * kL}).clone();
  return in;
}

TEST(Losses, IdenticalInputsGiveZeroExceptTheCosineTerm) {
  const LossWeights w;
  Stage2LossInputs in = full_inputs();
  in.pose_pred.requires_grad_(true);
  const LossTerms t = stage2_loss(in, parents(), Stage2Terms::full(), w);
  for (const char* name : {"mpjpe", "heatmap_rec_left", "heatmap_rec_right",
                           "limb_heatmap_rec_left", "limb_heatmap_rec_right", "rot"}) {
    EXPECT_NEAR(value(t.at(name)), 0.0, 1e-9) << name;
  }
  // Identical poses: every one of the 15 bones has cosine 1, weighted λ_cos·λ_mpjpe = −0.001.
  EXPECT_NEAR(value(t.at("cos_sim")), -0.01 * 0.1 * 15.0, 1e-7);
  EXPECT_NEAR(value(t.total), -0.015, 1e-7);
  // λ_mpjpe follows the pose unit (10 on metres); the unit-free cosine term must not follow it.
  LossWeights metres;
  metres.mpjpe = 10.0;
  EXPECT_NEAR(value(stage2_loss(in, parents(), Stage2Terms::full(), metres).at("cos_sim")), -0.015,
              1e-7);
  // ‖0‖ has no derivative; the gradient must still be finite (PyTorch's convention: zero).
  t.total.backward();
  EXPECT_TRUE(torch::isfinite(in.pose_pred.grad()).all().item<bool>());

  const torch::Tensor maps = torch::rand({kB, 2 * kK, kS, kS});
  EXPECT_EQ(value(joint_heatmap_loss(maps, maps, w).total), 0.0);
  const torch::Tensor pe = torch::rand({kB, 4 * kL, kS, kS});
  EXPECT_EQ(value(pe_heatmap_loss(pe, pe, in.pixel_lengths, w).total), 0.0);
}

TEST(Losses, MpjpeOfAKnownOffset) {
  const torch::Tensor gt = random_pose();
  // Every joint off by (3, 4, 0): MPJPE 5 in the poses' unit (here call it cm).
  const torch::Tensor shifted = gt + torch::tensor({3.0f, 4.0f, 0.0f});
  EXPECT_NEAR(value(mpjpe(shifted, gt)), 5.0, 1e-5);
  // Half the joints off by 2 along z, the others exact: the mean is 1.
  torch::Tensor half = gt.clone();
  half.index({torch::indexing::Slice(), torch::indexing::Slice(0, kJ / 2), 2}) += 2.0;
  EXPECT_NEAR(value(mpjpe(half, gt)), 1.0, 1e-5);
  // In metres the same poses give the same error / 100: the unit is the caller's.
  EXPECT_NEAR(value(mpjpe(shifted / 100.0, gt / 100.0)), 0.05, 1e-7);

  Stage2LossInputs in = full_inputs();
  in.pose_pred = in.pose_gt + torch::tensor({3.0f, 4.0f, 0.0f});
  const LossTerms t = stage2_loss(in, parents(), Stage2Terms::full(), LossWeights{});
  EXPECT_NEAR(value(t.at("mpjpe")), 0.1 * 5.0, 1e-6);
}

TEST(Losses, BoneCosineCountsFifteenBonesAndIgnoresScale) {
  const torch::Tensor gt = random_pose();
  EXPECT_NEAR(value(bone_cosine_sum(gt, gt, parents())), 15.0, 1e-5);
  // A uniformly scaled pose has the same bone directions.
  EXPECT_NEAR(value(bone_cosine_sum(gt * 2.5, gt, parents())), 15.0, 1e-5);
  // A point-mirrored pose reverses every bone.
  EXPECT_NEAR(value(bone_cosine_sum(-gt, gt, parents())), -15.0, 1e-5);
  // Translation does not change bones.
  EXPECT_NEAR(value(bone_cosine_sum(gt + 7.0, gt, parents())), 15.0, 1e-5);
  // One bone (neck ← head) turned by 90°, everything below it moved along so no other bone turns.
  torch::Tensor turned = gt.clone();
  const torch::Tensor bone = gt[0][1] - gt[0][0];
  const torch::Tensor perpendicular = torch::cross(bone, torch::tensor({0.0f, 0.0f, 1.0f}), 0);
  const torch::Tensor rotated = perpendicular / perpendicular.norm() * bone.norm();
  turned.index_put_({0, torch::indexing::Slice(1)},
                    gt[0].index({torch::indexing::Slice(1)}) - bone + rotated);
  // Sample 0 has 14 bones of cosine 1 and one of 0, sample 1 has 15: mean 14.5.
  EXPECT_NEAR(value(bone_cosine_sum(turned, gt, parents())), 14.5, 1e-4);
}

TEST(Losses, OneOverPixelLengthWeighting) {
  // Two limbs, lengths 1 and 4, maps of cos and sin groups: [ℓ0, ℓ1, ℓ0, ℓ1].
  const torch::Tensor lengths = torch::tensor({{1.0f, 4.0f}});
  const torch::Tensor tiled = tile_pixel_lengths(lengths, 4);
  ASSERT_EQ(tiled.sizes(), (std::vector<int64_t>{1, 4, 1, 1}));
  EXPECT_TRUE(torch::equal(tiled.flatten(), torch::tensor({1.0f, 4.0f, 1.0f, 4.0f})));
  // Unit error everywhere: per-channel weights 1, 1/4, 1, 1/4 → mean 0.625.
  const torch::Tensor target = torch::zeros({1, 4, 3, 3});
  EXPECT_NEAR(value(length_normalised_mse(target + 1.0, target, lengths)), 0.625, 1e-7);

  // Stereo: left as above (0.625); right lengths (2, 2) with error 2 → 4/2 = 2.
  const torch::Tensor gt = torch::zeros({1, 8, 3, 3});
  torch::Tensor pred = gt.clone();
  pred.index({torch::indexing::Slice(), torch::indexing::Slice(0, 4)}) += 1.0;
  pred.index({torch::indexing::Slice(), torch::indexing::Slice(4, 8)}) += 2.0;
  const torch::Tensor stereo_lengths = torch::tensor({{{1.0f, 4.0f}, {2.0f, 2.0f}}});
  LossWeights w;
  w.rot_heatmap = 3.0;
  const LossTerms t = pe_heatmap_loss(pred, gt, stereo_lengths, w);
  EXPECT_NEAR(value(t.at("limb_heatmap_left")), 3.0 * 0.625, 1e-6);
  EXPECT_NEAR(value(t.at("limb_heatmap_right")), 3.0 * 2.0, 1e-6);
  EXPECT_NEAR(value(t.total), 3.0 * 2.625, 1e-6);
}

TEST(Losses, ForegroundWeightCountsTargetPixelsMoreAndZeroIsTheReferenceMse) {
  // One of four pixels carries the target: all-zero prediction errs there only.
  const torch::Tensor target = torch::tensor({0.f, 0.f, 1.f, 0.f}).reshape({1, 1, 2, 2});
  const torch::Tensor zero = torch::zeros_like(target);
  EXPECT_NEAR(value(heatmap_mse(zero, target)), 0.25, 1e-7);
  EXPECT_NEAR(value(heatmap_mse(zero, target, 9.0)), 2.5, 1e-6);
  // Background errors keep weight 1.
  const torch::Tensor background_error =
      target + torch::tensor({1.f, 0.f, 0.f, 0.f}).reshape({1, 1, 2, 2});
  EXPECT_NEAR(value(heatmap_mse(background_error, target, 9.0)), 0.25, 1e-7);
  // Negative PE values are foreground too.
  EXPECT_NEAR(value(heatmap_mse(zero, -target, 9.0)), 2.5, 1e-6);
  LossWeights weights;
  EXPECT_EQ(weights.heatmap_foreground, 0.0) << "the default must be the reference's loss";
}

TEST(Losses, JointHeatmapLossIsMsePerViewSummed) {
  const torch::Tensor gt = torch::rand({kB, 2 * kK, kS, kS});
  torch::Tensor pred = gt.clone();
  pred.index({torch::indexing::Slice(), torch::indexing::Slice(0, kK)}) += 0.5;
  LossWeights w;
  const LossTerms t = joint_heatmap_loss(pred, gt, w);
  EXPECT_NEAR(value(t.at("heatmap_left")), 0.25, 1e-6);
  EXPECT_NEAR(value(t.at("heatmap_right")), 0.0, 1e-9);
  w.heatmap = 2.0;
  EXPECT_NEAR(value(joint_heatmap_loss(pred, gt, w).total), 0.5, 1e-6);
  EXPECT_THROW(joint_heatmap_loss(pred, gt.slice(1, 0, 2 * kK - 1), w), std::invalid_argument);
}

TEST(Losses, OrientationLossRegressesUnitVectors) {
  Stage2LossInputs in = full_inputs();
  // A zero prediction against unit vectors: each limb's 3 squared components sum to 1 → 1/3.
  in.limb_rot_pred = torch::zeros({kB, 3 * kL});
  LossWeights w;
  EXPECT_NEAR(value(stage2_loss(in, parents(), Stage2Terms::full(), w).at("rot")), 1.0 / 3.0, 1e-6);
  w.rot = 0.5;
  EXPECT_NEAR(value(stage2_loss(in, parents(), Stage2Terms::full(), w).at("rot")), 1.0 / 6.0, 1e-6);
}

TEST(Losses, ReconstructionTargetsAreDetachedAndUseGroundTruthLengths) {
  Stage2LossInputs in = full_inputs();
  in.joint_heatmaps.requires_grad_(true);  // as if straight from the stage-1 networks
  in.pe_heatmaps.requires_grad_(true);
  in.pixel_lengths.requires_grad_(true);
  in.limb_rot_gt.requires_grad_(true);
  in.joint_reconstruction = torch::zeros_like(in.joint_heatmaps).requires_grad_(true);
  in.pe_reconstruction = torch::zeros_like(in.pe_heatmaps).requires_grad_(true);
  in.limb_rot_pred = torch::zeros({kB, 3 * kL}).requires_grad_(true);
  const LossTerms t = stage2_loss(in, parents(), Stage2Terms::full(), LossWeights{});
  t.total.backward();
  EXPECT_FALSE(in.joint_heatmaps.grad().defined());
  EXPECT_FALSE(in.pe_heatmaps.grad().defined());
  EXPECT_FALSE(in.pixel_lengths.grad().defined());
  EXPECT_FALSE(in.limb_rot_gt.grad().defined());
  ASSERT_TRUE(in.joint_reconstruction.grad().defined());
  ASSERT_TRUE(in.pe_reconstruction.grad().defined());
  EXPECT_GT(value(in.joint_reconstruction.grad().abs().sum()), 0.0);
  EXPECT_GT(value(in.pe_reconstruction.grad().abs().sum()), 0.0);

  // The PE reconstruction term is 0.001·MSE(rec/√ℓ, P̂/√ℓ) per view with the given lengths.
  const torch::Tensor len = in.pixel_lengths.detach();
  const auto views = in.pe_heatmaps.detach().chunk(2, 1);
  const torch::Tensor left_expected =
      (views[0].pow(2) / len.select(1, 0).repeat({1, 2}).view({kB, 2 * kL, 1, 1})).mean();
  EXPECT_NEAR(value(t.at("limb_heatmap_rec_left")), 0.001 * value(left_expected), 1e-9);
  const torch::Tensor joint_left = in.joint_heatmaps.detach().chunk(2, 1)[0];
  EXPECT_NEAR(value(t.at("heatmap_rec_left")), 0.001 * value(joint_left.pow(2).mean()), 1e-9);
}

TEST(Losses, TotalIsTheSumOfTheTerms) {
  torch::manual_seed(3);
  Stage2LossInputs in = full_inputs();
  in.pose_pred = in.pose_gt + torch::randn({kB, kJ, 3});
  in.joint_reconstruction = torch::rand_like(in.joint_heatmaps);
  in.pe_reconstruction = torch::rand_like(in.pe_heatmaps);
  in.limb_rot_pred = torch::randn({kB, 3 * kL});
  const LossTerms t = stage2_loss(in, parents(), Stage2Terms::full(), LossWeights{});
  ASSERT_EQ(t.terms.size(), 7u);
  double sum = 0.0;
  for (const LossTerm& term : t.terms)
    sum += value(term.value);
  EXPECT_NEAR(value(t.total), sum, 1e-6);
  EXPECT_THROW(t.at("translation"), std::out_of_range);
}

TEST(Losses, BaselineVariantHasNoPeOrOrientationTerms) {
  Stage2LossInputs in = full_inputs();
  in.pe_heatmaps = torch::Tensor();
  in.pe_reconstruction = torch::Tensor();
  in.pixel_lengths = torch::Tensor();
  in.limb_rot_pred = torch::Tensor();
  in.limb_rot_gt = torch::Tensor();
  const LossTerms t = stage2_loss(in, parents(), Stage2Terms::baseline(), LossWeights{});
  std::vector<std::string> names;
  for (const LossTerm& term : t.terms)
    names.push_back(term.name);
  EXPECT_EQ(names, (std::vector<std::string>{"mpjpe", "cos_sim", "heatmap_rec_left",
                                             "heatmap_rec_right"}));
  // The full model needs its PE and orientation inputs.
  EXPECT_THROW(stage2_loss(in, parents(), Stage2Terms::full(), LossWeights{}),
               std::invalid_argument);
  // "sm" has no heatmap encoder, so no reconstruction at all.
  Stage2LossInputs sm = full_inputs();
  sm.joint_reconstruction = torch::Tensor();
  sm.pe_reconstruction = torch::Tensor();
  const LossTerms only = stage2_loss(sm, parents(), {false, false, true}, LossWeights{});
  EXPECT_EQ(only.terms.size(), 3u);
  EXPECT_TRUE(only.has("rot"));
}

TEST(LossWeights, DefaultsAreTheScriptValuesAndLoadReadsKeys) {
  const LossWeights d;
  EXPECT_EQ(d.mpjpe, 0.1);
  EXPECT_EQ(d.cos_sim, -0.001);  // λ_cos·λ_mpjpe of the scripts, the effective weight
  EXPECT_EQ(d.heatmap_rec, 0.001);
  EXPECT_EQ(d.rot_heatmap_rec, 0.001);
  EXPECT_EQ(d.rot, 1.0);
  EXPECT_EQ(d.heatmap, 1.0);
  EXPECT_EQ(d.rot_heatmap, 1.0);

  ConfigReader reader =
      ConfigReader::from_string("losses:\n  mpjpe: 1.0\n  cos_sim: -0.1\n  rot: 2\n", "test.yaml");
  ConfigReader section = reader.child("losses");
  LossWeights w;
  w.load(section);
  EXPECT_EQ(w.mpjpe, 1.0);
  EXPECT_EQ(w.cos_sim, -0.1);
  EXPECT_EQ(w.rot, 2.0);
  EXPECT_EQ(w.heatmap_rec, 0.001);  // absent keys keep their defaults
  EXPECT_TRUE(reader.unknown_keys().empty());

  for (const char* bad : {"mpjpe: fast\n", "rot: .nan\n", "heatmap: [1, 2]\n"}) {
    ConfigReader r = ConfigReader::from_string(bad, "bad.yaml");
    LossWeights x;
    EXPECT_THROW(x.load(r), ConfigError) << bad;
  }
}

}  // namespace
}  // namespace ego3dpose::model
