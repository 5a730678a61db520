// The inference form (fold_batchnorm): every eval-mode BatchNorm folded into the layer before it
// gives the unfolded network's outputs to float rounding, and training never sees the folds.
#include <gtest/gtest.h>

#include <ego3dpose/model/nn/folded.hpp>
#include <ego3dpose/model/nn/networks.hpp>

#include "model/model_test_util.hpp"

namespace ego3dpose::model {
namespace {

using test_util::tiny_config;

// Trained-looking BatchNorms: running statistics and affine parameters far from 0 / 1, so a
// fold that dropped or misplaced any term would show.
void randomise_batchnorms(torch::nn::Module& root) {
  torch::NoGradGuard no_grad;
  auto randomise = [](auto* bn) {
    bn->running_mean.uniform_(-0.5, 0.5);
    bn->running_var.uniform_(0.3, 2.0);
    bn->weight.uniform_(0.5, 1.5);
    bn->bias.uniform_(-0.3, 0.3);
  };
  for (const auto& m : root.modules()) {
    if (auto* b2 = m->as<torch::nn::BatchNorm2dImpl>()) randomise(b2);
    if (auto* b1 = m->as<torch::nn::BatchNorm1dImpl>()) randomise(b1);
  }
}

// max |a − b| relative to max |a|.
double relative_difference(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>() / std::max(a.abs().max().item<double>(), 1e-12);
}

Ego3DPoseOutput run(Ego3DPoseNet& net, const torch::Tensor& left, const torch::Tensor& right) {
  c10::InferenceMode inference;
  return net->forward(left, right, /*reconstruct=*/true);
}

// A prepacked weight (oneDNN's layout, made once) gives the plain convolution's output in the
// input's own memory layout; below the size threshold, transposed or not on the CPU, nothing is
// packed.
TEST(FoldedInference, PrepackedConvolutionEqualsThePlainOne) {
  torch::manual_seed(2);
  torch::nn::Conv2d conv(torch::nn::Conv2dOptions(6, 10, 3).stride(2).padding(1).bias(true));
  torch::nn::BatchNorm2d bn(10);
  randomise_batchnorms(*bn);
  bn->eval();
  FoldedConv packed = fold(conv, bn);
  const FoldedConv plain = packed;
  prepack_for_onednn(packed);  // 540 weights: under the default threshold
  EXPECT_FALSE(packed.packed.defined());
  prepack_for_onednn(packed, /*min_elements=*/0);
  if (!at::hasMKLDNN()) GTEST_SKIP() << "libtorch without oneDNN";
  ASSERT_TRUE(packed.packed.defined());
  c10::InferenceMode inference;
  for (const auto format : {at::MemoryFormat::Contiguous, at::MemoryFormat::ChannelsLast}) {
    const torch::Tensor x = torch::randn({2, 6, 15, 15}).contiguous(format);
    const torch::Tensor want = plain(x);
    const torch::Tensor got = packed(x);
    EXPECT_LT(relative_difference(want, got), 1e-5);
    EXPECT_TRUE(got.is_contiguous(format));
  }
  torch::nn::ConvTranspose2d deconv(torch::nn::ConvTranspose2dOptions(6, 10, 4).stride(2));
  FoldedConv transposed = fold(deconv, bn);
  prepack_for_onednn(transposed, 0);
  EXPECT_FALSE(transposed.packed.defined());
}

TEST(FoldedInference, LayerEqualsLayerThenBatchNorm) {
  torch::manual_seed(1);
  torch::nn::Conv2d conv(torch::nn::Conv2dOptions(5, 7, 3).stride(2).padding(1).bias(true));
  torch::nn::ConvTranspose2d deconv(
      torch::nn::ConvTranspose2dOptions(5, 7, 4).stride(2).padding(1));
  torch::nn::Linear linear(9, 6);
  torch::nn::BatchNorm2d bn2(7);
  torch::nn::BatchNorm1d bn1(6);
  randomise_batchnorms(*bn2);
  randomise_batchnorms(*bn1);
  bn2->eval();
  bn1->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor image = torch::randn({2, 5, 12, 12});
  const torch::Tensor row = torch::randn({4, 9});
  EXPECT_LT(relative_difference(bn2(conv(image)), fold(conv, bn2)(image)), 1e-6);
  EXPECT_LT(relative_difference(bn2(deconv(image)), fold(deconv, bn2)(image)), 1e-6);
  EXPECT_LT(relative_difference(bn1(linear(row)), fold(linear, bn1)(row)), 1e-6);
  // Without a BatchNorm the fold is the layer itself (a zero bias where it has none).
  torch::nn::Conv2d plain(torch::nn::Conv2dOptions(5, 7, 1).bias(false));
  EXPECT_LT(relative_difference(plain(image), fold(plain, nullptr)(image)), 1e-6);
}

// The shipped architecture (lite widths, 256-px input, geometric lifter) and the paper's
// stage 2 (tiny widths, every autoencoder part incl. the reconstructor's transposed convs).
TEST(FoldedInference, WholeModelEqualsTheUnfoldedForward) {
  ModelConfig lite = ModelConfig::from_preset("lite");
  lite.lifter.enabled = true;
  lite.lifter.members = 2;  // an ensemble: every member is folded
  for (const ModelConfig& config : {lite, tiny_config(Variant::kFull)}) {
    SCOPED_TRACE(config.lifter.enabled ? "lite + lifter" : "tiny autoencoder");
    torch::manual_seed(2);
    Ego3DPoseNet net(config);
    randomise_batchnorms(*net);
    if (net->autoencoder) test_util::randomise_pose_output(net->autoencoder);
    if (net->lifter) {
      torch::NoGradGuard no_grad;
      for (LifterMlp& member : net->lifter->members)
        member->output->weight.normal_(0.0, 0.05);  // a pose that depends on the input
    }
    net->eval();
    to_channels_last(*net);
    const int64_t s = config.image_size;
    const torch::Tensor left =
        torch::randn({2, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
    const torch::Tensor right =
        torch::randn({2, 3, s, s}).contiguous(at::MemoryFormat::ChannelsLast);
    const Ego3DPoseOutput unfolded = run(net, left, right);
    fold_batchnorm(*net);
    const Ego3DPoseOutput folded = run(net, left, right);

    EXPECT_LT(relative_difference(unfolded.joint_heatmaps, folded.joint_heatmaps), 1e-4);
    EXPECT_LT(relative_difference(unfolded.pe_heatmaps, folded.pe_heatmaps), 1e-4);
    // 1e-4 of the largest coordinate: under 0.1 mm on a pose 1 m across.
    EXPECT_LT(relative_difference(unfolded.stage2.pose, folded.stage2.pose), 1e-4);
    if (net->autoencoder) {
      EXPECT_LT(relative_difference(unfolded.stage2.limb_rot, folded.stage2.limb_rot), 1e-4);
      EXPECT_LT(relative_difference(unfolded.stage2.reconstruction, folded.stage2.reconstruction),
                1e-4);
    }
    // Every BatchNorm is bypassed: moving their statistics now changes nothing (a layer the
    // fold missed would still read its BatchNorm).
    {
      torch::NoGradGuard no_grad;
      for (const auto& m : net->modules()) {
        if (auto* b2 = m->as<torch::nn::BatchNorm2dImpl>()) b2->running_mean.add_(1.0);
        if (auto* b1 = m->as<torch::nn::BatchNorm1dImpl>()) b1->running_mean.add_(1.0);
      }
    }
    const Ego3DPoseOutput again = run(net, left, right);
    EXPECT_TRUE(torch::equal(folded.joint_heatmaps, again.joint_heatmaps));
    EXPECT_TRUE(torch::equal(folded.stage2.pose, again.stage2.pose));
  }
}

TEST(FoldedInference, TrainingUsesTheLiveLayers) {
  const ModelConfig config = tiny_config(Variant::kFull);
  torch::manual_seed(3);
  Ego3DPoseNet folded(config), reference(config);
  for (Ego3DPoseNet* net : {&folded, &reference}) {
    torch::manual_seed(4);  // the same weights and statistics in both
    Ego3DPoseNet fresh(config);
    torch::NoGradGuard no_grad;
    randomise_batchnorms(*fresh);
    auto source = fresh->named_parameters();
    for (auto& p : (*net)->named_parameters())
      p.value().copy_(source[p.key()]);
    auto buffers = fresh->named_buffers();
    for (auto& b : (*net)->named_buffers())
      b.value().copy_(buffers[b.key()]);
  }
  folded->eval();
  fold_batchnorm(*folded);
  folded->train();
  reference->train();
  const torch::Tensor left = torch::randn({4, 3, 64, 64}), right = torch::randn({4, 3, 64, 64});
  torch::NoGradGuard no_grad;
  // Batch statistics in both (training mode), so a folded layer would show as a difference.
  EXPECT_TRUE(torch::equal(folded->forward(left, right).joint_heatmaps,
                           reference->forward(left, right).joint_heatmaps));
}

}  // namespace
}  // namespace ego3dpose::model
