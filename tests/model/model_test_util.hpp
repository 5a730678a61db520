#pragma once
// Helpers shared by the model tests.

#include <ego3dpose/model/model_config.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace ego3dpose::model::test_util {

// The presets' components with tiny widths and 64×64 input (16×16 heatmaps), so CI is quick.
inline ModelConfig tiny_config(Variant variant = Variant::kFull) {
  ModelConfig c = ModelConfig::from_preset("lite");
  c.preset = "lite";
  c.variant = variant;
  c.image_size = 64;
  c.shared_heatmap_net = false;
  c.heatmap.trunk_width = 8;
  c.heatmap.lateral = {8, 8, 12, 16};
  c.heatmap.up = {8, 8, 16};
  c.egoglass.input_lateral = 4;
  c.egoglass.lateral = {8, 8, 8, 12, 16};
  c.egoglass.up = {8, 8, 16};
  c.egoglass.segmentation_up = {8, 4};
  c.autoencoder.conv = {8, 8, 8};
  c.autoencoder.fc = {16, 16};
  c.autoencoder.matcher_conv = {4, 4, 4};
  c.autoencoder.matcher_fc = {8, 8};
  return c;
}

// The tiny model with a small geometric lifter on top.
inline ModelConfig tiny_lifter_config() {
  ModelConfig config = tiny_config(Variant::kFull);
  config.lifter.enabled = true;
  config.lifter.hidden = 32;
  config.lifter.ray_grid = 17;
  return config;
}

// An untrained autoencoder gives the mean pose for every input (its pose decoder's last layer
// starts at zero); a random last layer makes the pose depend on the input, as a trained one's does.
inline void randomise_pose_output(Ego3DAutoencoder& autoencoder) {
  torch::NoGradGuard no_grad;
  autoencoder->pose_decoder->out->weight.normal_(0.0, 0.5);
  autoencoder->pose_decoder->out->bias.normal_(0.0, 0.5);
}

}  // namespace ego3dpose::model::test_util
