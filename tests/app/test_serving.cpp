// The network adapter of the daemon: a network output that cannot be a body goes out marked
// invalid (clients see valid: false; VMC holds the last good pose), never as a pose.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <ego3dpose/model/checkpoint_format.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

#include "model/model_test_util.hpp"
#include "serving.hpp"
#include "support/joint_error_tables.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

PoseFrame standing_pose() {
  PoseFrame pose;
  for (size_t j = 0; j < pose.joints_m.size() / 3; ++j) {
    pose.joints_m[3 * j + 1] = -0.9f + 0.1f * static_cast<float>(j);  // head down to the feet
  }
  pose.limb_directions.fill(0.5f);
  pose.confidence = 0.9f;
  pose.valid = true;
  return pose;
}

TEST(ImplausiblePose, ABodyPassesAndNonFiniteOrFarJointsAreNamed) {
  EXPECT_EQ(implausible_pose(standing_pose()), std::nullopt);

  PoseFrame nan = standing_pose();
  nan.joints_m[3 * 6 + 2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(implausible_pose(nan), "joint 6 is not finite");

  PoseFrame far = standing_pose();
  far.joints_m[3 * 12] = 3.0f;  // a foot 3 m to the side
  ASSERT_TRUE(implausible_pose(far).has_value());
  EXPECT_NE(implausible_pose(far)->find("joint 12 is 3."), std::string::npos)
      << *implausible_pose(far);

  PoseFrame limb = standing_pose();
  limb.limb_directions[4] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(implausible_pose(limb), "a limb direction is not finite");
}

// A checkpoint whose pose decoder outputs `bias` times each coordinate's index, whatever the input
// (the network's units are centimetres: 100 puts the joints metres apart).
std::string checkpoint_with_pose_bias(test::TempDir& dir, float bias) {
  torch::manual_seed(5);
  const model::ModelConfig config = model::test_util::tiny_config();
  model::Ego3DPoseNet net(config);
  {
    torch::NoGradGuard no_grad;
    net->autoencoder->pose_decoder->out->weight.zero_();
    auto& out = net->autoencoder->pose_decoder->out->bias;
    out.copy_(torch::arange(out.numel(), torch::kFloat) * bias);
  }
  model::CheckpointInfo info;
  info.model = config;
  info.stage = "untrained";
  const std::string path = dir.file("bias.ckpt");
  model::save_model(path, info, net);
  return path;
}

bool estimate_is_valid(const std::string& checkpoint, bool smoothing) {
  model::PoseEstimatorConfig config;
  config.checkpoint = checkpoint;
  config.threads = 1;
  model::PoseEstimator estimator(config);
  SmoothingConfig smooth;
  smooth.enabled = smoothing;
  EstimatorModel model(estimator, smooth);
  const std::vector<float> input(2 * 3 * 64 * 64, 0.1f);
  PoseFrame out;
  out.sequence = 7;
  model.estimate(input.data(), out);
  return out.valid;
}

TEST(EstimatorModel, ANetworkThatOutputsNaNOrAFarAwayBodyIsSentAsInvalid) {
  test::TempDir dir;
  EXPECT_TRUE(estimate_is_valid(checkpoint_with_pose_bias(dir, 1.0f), false));
  EXPECT_FALSE(estimate_is_valid(checkpoint_with_pose_bias(dir, std::nanf("")), false));
  EXPECT_FALSE(estimate_is_valid(checkpoint_with_pose_bias(dir, 100.0f), false));
  // The smoother must not turn an invalid pose back into a valid one.
  EXPECT_FALSE(estimate_is_valid(checkpoint_with_pose_bias(dir, std::nanf("")), true));
}

// With joint error tables in the checkpoint, each joint's stated error and confidence reach the
// pose, and the pose's confidence is its joints' mean (not the limb norms' constant).
TEST(EstimatorModel, StatesEachJointsErrorAndConfidenceFromTheCheckpointsTables) {
  test::TempDir dir;
  const std::string plain = checkpoint_with_pose_bias(dir, 0.01f);
  model::CheckpointFile file = model::read_checkpoint(plain);
  file.sections["joint_errors"] = test::graded_joint_error_tables(0.05F).to_json();
  const std::string stated = dir.file("stated.ckpt");
  model::write_checkpoint(stated, file.info, file.sections);

  model::PoseEstimatorConfig config;
  config.checkpoint = stated;
  config.threads = 1;
  model::PoseEstimator estimator(config);
  EstimatorModel model(estimator, SmoothingConfig{});
  const std::vector<float> input(2 * 3 * 64 * 64, 0.1f);
  PoseFrame out;
  model.estimate(input.data(), out);
  ASSERT_TRUE(out.valid);
  float sum = 0.0F;
  for (size_t j = 0; j < out.joint_confidence.size(); ++j) {
    EXPECT_TRUE(std::isfinite(out.joint_error_mm[j]) && out.joint_error_mm[j] > 0.0F) << j;
    EXPECT_GE(out.joint_confidence[j], 0.0F);
    EXPECT_LE(out.joint_confidence[j], 1.0F);
    sum += out.joint_confidence[j];
  }
  EXPECT_NEAR(out.confidence, sum / 16.0F, 1e-6F);
  // A joint of larger stated error than another in the fitting data states the larger error.
  EXPECT_GE(out.joint_error_mm[15], out.joint_error_mm[1]);

  config.checkpoint = plain;
  model::PoseEstimator without(config);
  EstimatorModel plain_model(without, SmoothingConfig{});
  PoseFrame unstated;
  plain_model.estimate(input.data(), unstated);
  EXPECT_TRUE(std::isnan(unstated.joint_error_mm[0]) && std::isnan(unstated.joint_confidence[0]));
}

}  // namespace
}  // namespace ego3dpose::app

namespace ego3dpose::app {
namespace {

model::LifterGeometry network_rays(const StereoRig& rig) {
  const preproc::StereoPreprocessor preprocessor(rig, preproc::PreprocConfig{});
  return model::LifterGeometry::from_cameras(
      preprocessor.output_camera(0), preprocessor.output_camera(1), rig.T_left_from_right(), 17);
}

TEST(LifterRigMismatch, IsSilentForTheTrainedRigAndNamesTheRigAndTheDifferenceOtherwise) {
  const std::string rigs = std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/";
  const StereoRig glasses = load_rig(rigs + "glasses-kb-1024.yaml");
  const StereoRig helmet = load_rig(rigs + "helmet-kb-1024.yaml");
  EXPECT_FALSE(
      lifter_rig_mismatch(network_rays(glasses), network_rays(glasses), "m.ckpt", glasses.name));
  const auto message =
      lifter_rig_mismatch(network_rays(glasses), network_rays(helmet), "m.ckpt", helmet.name);
  ASSERT_TRUE(message);
  EXPECT_NE(message->find("rig 'helmet-kb-1024'"), std::string::npos) << *message;
  // The helmet's cameras are 13 cm apart, the glasses' 10: the right camera is 30 mm off.
  EXPECT_NE(message->find("30 mm"), std::string::npos) << *message;
}

}  // namespace
}  // namespace ego3dpose::app
