// Shapes of every module, the paper preset's parameter count (reference §5.7), its forward cost
// (§5.8), the limb fold, and the detach that keeps the pose loss out of the Stereo Matcher.
#include <gtest/gtest.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/model_config.hpp>
#include <ego3dpose/model/nn/networks.hpp>

#include "model/model_test_util.hpp"

namespace ego3dpose::model {
namespace {

using test_util::tiny_config;

TEST(Networks, PaperPresetParameterCountMatchesReleasedModel) {
  // Construction only: a forward pass of the paper model is far too slow for CI.
  Ego3DPoseNet net(ModelConfig::from_preset("paper"));
  EXPECT_EQ(count_parameters(*net), 178'363'613);  // incl. both unused ResNet fc layers
  EXPECT_EQ(count_parameters(*net->joint_net), 36'143'562);
  EXPECT_EQ(count_parameters(*net->pe_net), 36'156'900);
  EXPECT_EQ(count_parameters(*net->autoencoder), 106'063'151);
  EXPECT_EQ(count_parameters(*net->joint_net->encoder), 11'689'512);
  EXPECT_EQ(count_parameters(*net->autoencoder->matcher->trunk->fc1), 33'560'576);
  EXPECT_EQ(count_parameters(*net->autoencoder->reconstructor->deconv3), 88'322);
}

TEST(Networks, PaperBaselineParameterCount) {
  ModelConfig c = ModelConfig::from_preset("paper");
  c.variant = Variant::kBaseline;
  Ego3DPoseNet net(c);
  EXPECT_EQ(count_parameters(*net->autoencoder), 70'668'678);
  EXPECT_EQ(count_parameters(*net), 106'812'240);
}

TEST(Networks, PaperEgoGlassParameterCountMatchesReleasedModel) {
  ModelConfig c = ModelConfig::from_preset("paper");
  c.variant = Variant::kEgoGlass;
  Ego3DPoseNet net(c);
  EXPECT_FALSE(net->joint_net);
  EXPECT_FALSE(net->shared_net);
  ASSERT_TRUE(net->left_net && net->right_net);
  // Reference §5.7: each view's U-Net with its segmentation branch, the unused fc and the three
  // unused full-resolution convs; the UnrealEgo baseline's autoencoder.
  EXPECT_EQ(count_parameters(*net->left_net), 19'424'187);
  EXPECT_EQ(count_parameters(*net->right_net), 19'424'187);
  EXPECT_EQ(count_parameters(*net->autoencoder), 70'668'678);
  EXPECT_EQ(count_parameters(*net), 109'517'052);
  EXPECT_EQ(net->heatmap_modules().size(), 2U);
}

TEST(Networks, TorchvisionParameterNames) {
  ResNet18Encoder enc(ResNet18Options{});
  auto params = enc->named_parameters();
  for (const char* name :
       {"conv1.weight", "bn1.weight", "layer1.0.conv1.weight", "layer2.0.downsample.0.weight",
        "layer2.0.downsample.1.bias", "layer4.1.bn2.weight", "fc.weight", "fc.bias"}) {
    EXPECT_TRUE(params.contains(name)) << name;
  }
  EXPECT_TRUE(enc->named_buffers().contains("layer3.1.bn1.running_var"));
}

TEST(Networks, ForwardCostMatchesReference) {
  ModelConfig paper = ModelConfig::from_preset("paper");
  EXPECT_NEAR(forward_macs(paper, /*reconstruct=*/false) / 1e9, 55.37, 0.02);
  EXPECT_NEAR(forward_macs(paper, /*reconstruct=*/true) / 1e9, 55.57, 0.02);
  paper.variant = Variant::kBaseline;
  EXPECT_NEAR(forward_macs(paper, /*reconstruct=*/true) / 1e9, 27.09, 0.02);  // §5.8 incl. rec.
  EXPECT_LT(forward_macs(ModelConfig::from_preset("lite")), 1.5e9);
  // §5.8: EgoGlass with its body-part branch 2 × 68.43 + 0.27 GMAC; without the branch (the
  // UnrealEgo version's cost, what inference runs) 7.89 per view.
  const double baseline_stage2 = forward_macs(paper, false) - stage1_macs(paper);
  paper.variant = Variant::kEgoGlass;
  EXPECT_NEAR(forward_macs(paper, /*reconstruct=*/true) / 1e9, 137.1, 0.1);
  EXPECT_NEAR((forward_macs(paper, false) - baseline_stage2) / 2e9, 7.89, 0.02);
}

TEST(Networks, ResNetAndDecoderShapes) {
  torch::manual_seed(0);
  ResNet18Encoder enc(ResNet18Options{8, false});
  torch::Tensor x = torch::randn({2, 3, 64, 64});
  ResNetFeatures f = enc->forward(x);
  EXPECT_EQ(f.layer1.sizes(), (std::vector<int64_t>{2, 8, 16, 16}));
  EXPECT_EQ(f.layer2.sizes(), (std::vector<int64_t>{2, 16, 8, 8}));
  EXPECT_EQ(f.layer3.sizes(), (std::vector<int64_t>{2, 32, 4, 4}));
  EXPECT_EQ(f.layer4.sizes(), (std::vector<int64_t>{2, 64, 2, 2}));

  HeatmapNetConfig hc;
  hc.trunk_width = 8;
  hc.lateral = {8, 8, 12, 16};
  hc.up = {8, 8, 16};
  HeatmapNet net(HeatmapNetOptions{hc, 15});
  torch::Tensor out = net->forward(x, torch::randn({2, 3, 64, 64}));
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{2, 30, 16, 16}));
}

TEST(Networks, BlockShapes) {
  torch::manual_seed(4);
  EXPECT_EQ(ConvBlock(4, 6)->forward(torch::randn({3, 4, 16, 16})).sizes(),
            (std::vector<int64_t>{3, 6, 8, 8}));
  EXPECT_EQ(DeconvBlock(6, 5)->forward(torch::randn({3, 6, 8, 8})).sizes(),
            (std::vector<int64_t>{3, 5, 16, 16}));
  EXPECT_EQ(FcBlock(7, 9)->forward(torch::randn({3, 7})).sizes(), (std::vector<int64_t>{3, 9}));
  EXPECT_EQ(Mlp(7, std::vector<int64_t>{5, 5}, 3)->forward(torch::randn({3, 7})).sizes(),
            (std::vector<int64_t>{3, 3}));
  HeatmapEncoderOptions e;
  e.in_channels = 10;
  e.heatmap_size = 16;
  e.conv = {4, 6, 8};
  e.fc = {12, 10};
  e.out_features = 20;
  HeatmapEncoder enc(e);
  EXPECT_EQ(enc->fc1->fc->weight.size(1), 8 * 2 * 2);
  EXPECT_EQ(enc->forward(torch::randn({3, 10, 16, 16})).sizes(), (std::vector<int64_t>{3, 20}));
  HeatmapReconstructorOptions r;
  r.latent = 20;
  r.heatmap_size = 16;
  r.conv = {4, 6, 8};
  r.fc = {12, 10};
  r.out_channels = 10;
  EXPECT_EQ(HeatmapReconstructor(r)->forward(torch::randn({3, 20})).sizes(),
            (std::vector<int64_t>{3, 10, 16, 16}));
  StereoMatcherOptions m;
  m.heatmap_size = 16;
  m.rows_per_sample = 14;
  m.conv = {4, 4, 4};
  m.fc = {8, 8};
  EXPECT_EQ(StereoMatcher(m)->forward(torch::randn({2 * 14, 4, 16, 16})).sizes(),
            (std::vector<int64_t>{2, 42}));
}

TEST(Networks, PaperDecoderHasThe516Quirk) {
  StereoDecoderOptions d;
  d.in_channels = {128, 256, 512, 1024};
  d.lateral = {128, 256, 516, 1024};
  d.up = {512, 512, 1024};
  d.out_channels = 30;
  StereoDecoder dec(d);
  EXPECT_EQ(dec->conv_up3->weight.size(1), 1540);
  EXPECT_EQ(dec->conv_up2->weight.size(1), 1280);
  EXPECT_EQ(dec->conv_up1->weight.size(1), 640);
}

TEST(Networks, EveryVariantForwardShapes) {
  for (Variant v : {Variant::kBaseline, Variant::kBaselinePH, Variant::kBaselineSM, Variant::kFull,
                    Variant::kHeOd, Variant::kSmOnly, Variant::kEgoGlass}) {
    SCOPED_TRACE(to_string(v));
    torch::manual_seed(1);
    ModelConfig c = tiny_config(v);
    Ego3DPoseNet net(c);
    const VariantParts p = variant_parts(v);
    Ego3DPoseOutput out =
        net->forward(torch::randn({2, 3, 64, 64}), torch::randn({2, 3, 64, 64}), true);
    EXPECT_EQ(out.stage2.pose.sizes(), (std::vector<int64_t>{2, 16, 3}));
    EXPECT_EQ(out.joint_heatmaps.defined(), p.joint_heatmaps);
    EXPECT_EQ(out.pe_heatmaps.defined(), p.pe_heatmaps);
    if (p.joint_heatmaps) {
      EXPECT_EQ(out.joint_heatmaps.sizes(), (std::vector<int64_t>{2, 30, 16, 16}));
    }
    if (p.pe_heatmaps) {
      EXPECT_EQ(out.pe_heatmaps.sizes(), (std::vector<int64_t>{2, 56, 16, 16}));
    }
    const bool has_rot = p.stereo_matcher || p.orientation_decoder;
    ASSERT_EQ(out.stage2.limb_rot.defined(), has_rot);
    if (has_rot) {
      EXPECT_EQ(out.stage2.limb_rot.sizes(), (std::vector<int64_t>{2, 42}));
    }
    ASSERT_EQ(out.stage2.reconstruction.defined(), p.heatmap_encoder);
    if (p.heatmap_encoder) {
      const int64_t in = 30 + (p.encoder_sees_pe ? 56 : 0);
      EXPECT_EQ(out.stage2.reconstruction.sizes(), (std::vector<int64_t>{2, in, 16, 16}));
      EXPECT_EQ(out.stage2.latent.sizes(), (std::vector<int64_t>{2, 20}));
    }
  }
}

TEST(Networks, OneMapPerLimbRepresentationsShrinkEveryPePath) {
  // Table 5's line, angle and depth maps: 14 maps per view instead of trig's 28, in each module
  // that reads them; B+SM reads joint heatmaps and keeps its 4-channel matcher.
  for (targets::PeRepresentation r :
       {targets::PeRepresentation::kLine, targets::PeRepresentation::kAngle,
        targets::PeRepresentation::kDepth}) {
    for (Variant v : {Variant::kFull, Variant::kBaselinePH, Variant::kHeOd, Variant::kSmOnly,
                      Variant::kBaselineSM}) {
      SCOPED_TRACE(targets::to_string(r) + " " + to_string(v));
      torch::manual_seed(1);
      ModelConfig c = tiny_config(v);
      c.pe_representation = r;
      Ego3DPoseNet net(c);
      const VariantParts p = variant_parts(v);
      Ego3DPoseOutput out =
          net->forward(torch::randn({2, 3, 64, 64}), torch::randn({2, 3, 64, 64}), true);
      EXPECT_EQ(out.stage2.pose.sizes(), (std::vector<int64_t>{2, 16, 3}));
      if (p.pe_heatmaps) {
        EXPECT_EQ(out.pe_heatmaps.sizes(), (std::vector<int64_t>{2, 28, 16, 16}));
      }
      if (p.heatmap_encoder) {
        const int64_t in = 30 + (p.encoder_sees_pe ? 28 : 0);
        EXPECT_EQ(out.stage2.reconstruction.sizes(), (std::vector<int64_t>{2, in, 16, 16}));
      }
      if (p.stereo_matcher) {
        EXPECT_EQ(net->autoencoder->matcher->options.in_channels, p.matcher_on_joints ? 4 : 2);
      }
      if (p.stereo_matcher || p.orientation_decoder) {
        EXPECT_EQ(out.stage2.limb_rot.sizes(), (std::vector<int64_t>{2, 42}));
      }
    }
  }
}

TEST(Networks, SharedHeatmapNetSplitsBothHeads) {
  ModelConfig c = tiny_config(Variant::kFull);
  c.shared_heatmap_net = true;
  Ego3DPoseNet net(c);
  EXPECT_FALSE(net->joint_net);
  EXPECT_FALSE(net->pe_net);
  ASSERT_TRUE(net->shared_net);
  torch::Tensor l = torch::randn({1, 3, 64, 64});
  torch::Tensor r = torch::randn({1, 3, 64, 64});
  net->eval();
  torch::Tensor joint, pe;
  net->heatmaps(l, r, joint, pe);
  torch::Tensor raw = net->shared_net->forward(l, r);
  ASSERT_EQ(raw.size(1), 2 * (15 + 28));
  EXPECT_TRUE(torch::equal(joint.slice(1, 0, 15), raw.slice(1, 0, 15)));
  EXPECT_TRUE(torch::equal(joint.slice(1, 15, 30), raw.slice(1, 43, 58)));
  EXPECT_TRUE(torch::equal(pe.slice(1, 0, 28), raw.slice(1, 15, 43)));
  EXPECT_TRUE(torch::equal(pe.slice(1, 28, 56), raw.slice(1, 58, 86)));
}

TEST(Networks, EgoGlassViewsHaveTheirOwnNetworksAndABodyPartBranch) {
  torch::manual_seed(5);
  ModelConfig c = tiny_config(Variant::kEgoGlass);
  c.shared_heatmap_net = true;  // ignored: EgoGlass has a network per view
  Ego3DPoseNet net(c);
  ASSERT_TRUE(net->left_net && net->right_net);
  EXPECT_FALSE(net->shared_net);
  EXPECT_FALSE(
      torch::equal(net->left_net->encoder->conv1->weight, net->right_net->encoder->conv1->weight));
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor l = torch::randn({2, 3, 64, 64});
  const torch::Tensor r = torch::randn({2, 3, 64, 64});
  torch::Tensor joint, pe, body_parts, joint_training;
  net->heatmaps(l, r, joint, pe);
  EXPECT_FALSE(pe.defined());
  ASSERT_EQ(joint.sizes(), (std::vector<int64_t>{2, 30, 16, 16}));
  net->heatmaps_and_body_parts(l, r, joint_training, body_parts);
  EXPECT_TRUE(torch::equal(joint, joint_training));
  // The lite preset's branch stops at S/2; the reference's goes on to S, and a head on the
  // heatmaps' features stays at S/4.
  EXPECT_EQ(c.egoglass.body_part_stages, 1);
  EXPECT_EQ(body_parts.sizes(), (std::vector<int64_t>{2, 8, 32, 32}));
  for (const auto& [stages, size] : std::vector<std::pair<int, int64_t>>{{2, 64}, {0, 16}}) {
    ModelConfig staged = c;
    staged.egoglass.body_part_stages = stages;
    EXPECT_EQ(staged.body_part_size(), size);
    Ego3DPoseNet other(staged);
    other->eval();
    torch::Tensor j, parts;
    other->heatmaps_and_body_parts(l, r, j, parts);
    EXPECT_EQ(parts.sizes(), (std::vector<int64_t>{2, 8, size, size})) << stages;
  }
  // No stereo fusion before stage 2: each view's maps come from its own image alone.
  torch::Tensor joint_other, pe_other;
  net->heatmaps(torch::randn({2, 3, 64, 64}), r, joint_other, pe_other);
  EXPECT_TRUE(torch::equal(joint.slice(1, 15, 30), joint_other.slice(1, 15, 30)));
  EXPECT_FALSE(torch::equal(joint.slice(1, 0, 15), joint_other.slice(1, 0, 15)));
  // A network without the branch says so.
  Ego3DPoseNet full(tiny_config(Variant::kFull));
  EXPECT_THROW(full->heatmaps_and_body_parts(l, r, joint, body_parts), std::logic_error);
}

TEST(Networks, LimbFoldPutsEachLimbsFourMapsInOneRow) {
  Ego3DAutoencoder ae(tiny_config(Variant::kFull));
  // Channel value = channel index, so each folded row's content names its source channels.
  torch::Tensor pe = torch::arange(56, torch::kFloat).view({1, 56, 1, 1}).expand({2, 56, 16, 16});
  pe = pe + torch::tensor({0.0F, 100.0F}).view({2, 1, 1, 1});
  torch::Tensor folded = ae->fold_limbs(torch::Tensor(), pe.contiguous());
  ASSERT_EQ(folded.sizes(), (std::vector<int64_t>{28, 4, 16, 16}));
  for (int64_t b = 0; b < 2; ++b) {
    for (int64_t limb = 0; limb < 14; ++limb) {
      for (int64_t g = 0; g < 4; ++g) {  // L cos, L sin, R cos, R sin
        EXPECT_FLOAT_EQ(folded[b * 14 + limb][g][3][5].item<float>(),
                        static_cast<float>(g * 14 + limb + 100 * b));
      }
    }
  }
}

TEST(Networks, LimbFoldWithOneMapPerLimbPairsTheTwoViews) {
  ModelConfig c = tiny_config(Variant::kFull);
  c.pe_representation = targets::PeRepresentation::kLine;
  Ego3DAutoencoder ae(c);
  torch::Tensor pe =
      torch::arange(28, torch::kFloat).view({1, 28, 1, 1}).expand({1, 28, 16, 16}).contiguous();
  torch::Tensor folded = ae->fold_limbs(torch::Tensor(), pe);
  ASSERT_EQ(folded.sizes(), (std::vector<int64_t>{14, 2, 16, 16}));
  for (int64_t limb = 0; limb < 14; ++limb) {
    EXPECT_FLOAT_EQ(folded[limb][0][2][2].item<float>(), static_cast<float>(limb));       // left
    EXPECT_FLOAT_EQ(folded[limb][1][2][2].item<float>(), static_cast<float>(14 + limb));  // right
  }
}

TEST(Networks, MatcherOnJointsReadsEachLimbsTwoJointHeatmaps) {
  Ego3DAutoencoder ae(tiny_config(Variant::kBaselineSM));
  torch::Tensor joint =
      torch::arange(30, torch::kFloat).view({1, 30, 1, 1}).expand({1, 30, 16, 16}).contiguous();
  torch::Tensor folded = ae->fold_limbs(joint, torch::Tensor());
  ASSERT_EQ(folded.sizes(), (std::vector<int64_t>{14, 4, 16, 16}));
  // Limb 6: upperarm_l (2) → thigh_l (8); heatmap channel = joint − 1.
  EXPECT_FLOAT_EQ(folded[6][0][0][0].item<float>(), 1.0F);
  EXPECT_FLOAT_EQ(folded[6][1][0][0].item<float>(), 7.0F);
  EXPECT_FLOAT_EQ(folded[6][2][0][0].item<float>(), 16.0F);
  EXPECT_FLOAT_EQ(folded[6][3][0][0].item<float>(), 22.0F);
}

TEST(Networks, NoGradientReachesStereoMatcherFromPoseLoss) {
  torch::manual_seed(2);
  Ego3DAutoencoder ae(tiny_config(Variant::kFull));
  ae->train();
  // The zero-initialised last layer passes no gradient back on the first step; a trained one
  // does, and that is the case this test is about.
  test_util::randomise_pose_output(ae);
  torch::Tensor joint = torch::rand({4, 30, 16, 16});
  torch::Tensor pe = torch::rand({4, 56, 16, 16});
  AutoencoderOutput out = ae->forward(joint, pe, false);
  out.pose.pow(2).mean().backward();
  for (const auto& p : ae->matcher->parameters()) {
    EXPECT_TRUE(!p.grad().defined() || p.grad().abs().max().item<float>() == 0.0F);
  }
  float encoder_grad = 0.0F;
  for (const auto& p : ae->encoder->parameters()) {
    if (p.grad().defined()) encoder_grad += p.grad().abs().sum().item<float>();
  }
  EXPECT_GT(encoder_grad, 0.0F);

  // The orientation loss does train the matcher.
  ae->zero_grad();
  out = ae->forward(joint, pe, false);
  out.limb_rot.pow(2).mean().backward();
  float matcher_grad = 0.0F;
  for (const auto& p : ae->matcher->parameters()) {
    if (p.grad().defined()) matcher_grad += p.grad().abs().sum().item<float>();
  }
  EXPECT_GT(matcher_grad, 0.0F);
}

TEST(Networks, AutoencoderInitialisation) {
  torch::manual_seed(3);
  ModelConfig c = ModelConfig::from_preset("lite");
  Ego3DAutoencoder ae(c);
  // BatchNorm2d weights ~ U(0.02, 1); BatchNorm1d keeps 1 (reference §5.6).
  torch::Tensor w2 = ae->encoder->conv1->bn->weight;
  EXPECT_GE(w2.min().item<float>(), 0.02F);
  EXPECT_LE(w2.max().item<float>(), 1.0F);
  EXPECT_LT(w2.max().item<float>() - w2.min().item<float>(), 0.999F);
  EXPECT_GT(w2.std().item<float>(), 0.05F);
  EXPECT_TRUE(torch::all(ae->encoder->fc1->bn->weight == 1.0F).item<bool>());
  // Kaiming-normal fan_in, bias 0.
  torch::Tensor fw = ae->encoder->fc1->fc->weight;
  const double expected_std = std::sqrt(2.0 / static_cast<double>(fw.size(1)));
  EXPECT_NEAR(fw.std().item<double>(), expected_std, 0.05 * expected_std);
  EXPECT_EQ(ae->encoder->fc1->fc->bias.abs().max().item<float>(), 0.0F);
}

TEST(Networks, PoseOutputIsDestandardisedAndStartsAtTheMeanPose) {
  torch::manual_seed(4);
  for (Variant v : {Variant::kBaseline, Variant::kFull, Variant::kSmOnly}) {
    Ego3DAutoencoder ae(tiny_config(v));
    ae->eval();
    const VariantParts parts = variant_parts(v);
    const torch::Tensor joint =
        parts.joint_heatmaps ? torch::rand({2, 30, 16, 16}) : torch::Tensor();
    const torch::Tensor pe = parts.pe_heatmaps ? torch::rand({2, 56, 16, 16}) : torch::Tensor();
    EXPECT_FALSE(ae->has_pose_statistics());
    // Buffers, not parameters: the variant's architecture (and parameter count) is the paper's.
    const int64_t params = count_parameters(*ae);
    const torch::Tensor mean = torch::randn({16, 3});
    const torch::Tensor std = torch::rand({16, 3}) + 0.5;
    ae->set_pose_statistics(mean, std);
    EXPECT_TRUE(ae->has_pose_statistics());
    EXPECT_EQ(count_parameters(*ae), params);
    torch::NoGradGuard no_grad;
    // The zero last layer: every input gives the mean pose.
    AutoencoderOutput out = ae->forward(joint, pe, false);
    EXPECT_TRUE(torch::allclose(out.pose, mean.expand({2, 16, 3}))) << to_string(v);
    // pose = raw·std + mean, raw the decoder's standardised output.
    ae->pose_decoder->out->bias.normal_();
    out = ae->forward(joint, pe, false);
    const torch::Tensor raw = ae->pose_decoder->out->bias.view({16, 3});
    EXPECT_TRUE(torch::allclose(out.pose[1], raw * std + mean, 1e-5, 1e-6)) << to_string(v);
    auto buffers = ae->named_buffers();
    EXPECT_TRUE(buffers.contains(kPoseMeanBuffer));
    EXPECT_TRUE(buffers.contains(kPoseStdBuffer));
    EXPECT_THROW(ae->set_pose_statistics(torch::zeros({15, 3}), std), std::invalid_argument);
  }
}

TEST(Networks, VariantNamesRoundTrip) {
  for (const char* name : {"baseline", "b+ph", "b+sm", "full", "he+od", "sm", "egoglass"}) {
    EXPECT_EQ(to_string(variant_from_string(name)), name);
  }
  EXPECT_THROW(variant_from_string("fancy"), std::invalid_argument);
  EXPECT_THROW(ModelConfig::from_preset("huge"), std::invalid_argument);
}

TEST(Networks, PeRepresentationIsReadWrittenAndChecked) {
  ModelConfig c;
  ConfigReader ok = ConfigReader::from_string("preset: lite\npe_representation: depth\n", "m.yaml");
  c.load(ok);
  EXPECT_EQ(c.pe_representation, targets::PeRepresentation::kDepth);
  EXPECT_EQ(c.num_pe_maps(), 14);
  ModelConfig back;
  ConfigReader json = ConfigReader::from_string(c.to_json(), "model.json");
  back.load(json);
  EXPECT_EQ(back.pe_representation, targets::PeRepresentation::kDepth);
  // Checkpoints written before the key existed hold trig maps.
  ModelConfig old;
  ConfigReader none = ConfigReader::from_string("preset: lite\n", "old.json");
  old.load(none);
  EXPECT_EQ(old.pe_representation, targets::PeRepresentation::kTrig);
  EXPECT_EQ(old.num_pe_maps(), 28);
  ConfigReader bad = ConfigReader::from_string("pe_representation: sin\n", "bad.yaml");
  try {
    ModelConfig m;
    m.load(bad);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("pe_representation"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("trig, line, angle, depth"), std::string::npos);
  }
}

}  // namespace
}  // namespace ego3dpose::model
