#pragma once
// Checkpoint files: the network's weights with everything needed to rebuild and use it
// (model config, preset, variant, joint set, normalisation, source revision, training progress),
// plus optional extra sections (optimiser state for resume). Written atomically.
//
// The container (header, metadata, sections, CheckpointError) is checkpoint_format.hpp's.
//
// Also: a loader for converted torchvision ResNet-18 weights (see load_torchvision_resnet18).
//
// Thread contract: free functions; safe from any thread on distinct modules/files.

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <torch/torch.h>

#include <ego3dpose/model/checkpoint_format.hpp>
#include <ego3dpose/model/model_config.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace ego3dpose::model {

// Module parameters and buffers, by their dotted names, into archive bytes and back.
std::string serialize_module(const torch::nn::Module& module);
// Loads every parameter and buffer of `module` from `bytes`; throws CheckpointError naming the
// first missing key or shape mismatch (`what` names the file for the message). The one
// exception: the stage-2 standardisation buffers (kPoseMeanBuffer, kPoseStdBuffer), which older
// checkpoints lack, load as mean 0 / std 1, the network those checkpoints were trained as.
void deserialize_module(torch::nn::Module& module, const std::string& bytes,
                        const std::string& what);
std::string serialize_optimizer(const torch::optim::Optimizer& optimizer);
void deserialize_optimizer(torch::optim::Optimizer& optimizer, const std::string& bytes,
                           const std::string& what);

// Convenience: the network alone.
void save_model(const std::string& path, const CheckpointInfo& info, Ego3DPoseNet& net);
// Builds the network from the file's config and loads its weights; info is filled when given.
// `sections`, when given, receives the file's sections other than the weights ("joint_errors",
// "trainer", ...).
Ego3DPoseNet load_model(const std::string& path, CheckpointInfo* info = nullptr,
                        std::map<std::string, std::string>* sections = nullptr);
// Copies the heatmap networks (stage 1) of the model in `path` into `net`, whatever stage 2 the
// two have (the paper's autoencoder or the geometric lifter). Throws CheckpointError naming the
// file when it lacks a heatmap network `net` has, or its shapes differ.
void copy_heatmap_networks(Ego3DPoseNet& net, const std::string& path);

// Converted torchvision ResNet-18 (ImageNet) weights. Expected file: a Python dict of tensors
// with torchvision's state_dict names, saved with torch.save, e.g.
//   import torch, torchvision
//   m = torchvision.models.resnet18(weights="IMAGENET1K_V1")
//   torch.save({k: v for k, v in m.state_dict().items()}, "resnet18_imagenet.pt")
// (a plain dict, not the OrderedDict itself). Loads conv1, bn1, layer1..layer4 (and fc when the
// encoder keeps it); the encoder's width must be 64. Returns the number of tensors loaded.
// Throws CheckpointError naming a missing key or a shape mismatch.
int load_torchvision_resnet18(ResNet18Encoder& encoder, const std::string& path);
// Writes an encoder's weights in that format (for tests and for exporting).
void save_torchvision_format(const ResNet18Encoder& encoder, const std::string& path);
// Writes any name → tensor dict in that format (torch.load reads it as a dict), atomically.
void save_tensor_dict(const std::map<std::string, torch::Tensor>& tensors, const std::string& path);

}  // namespace ego3dpose::model
