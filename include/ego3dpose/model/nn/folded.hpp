#pragma once
// Inference form of Conv/Linear + BatchNorm pairs: the eval-mode BatchNorm folded into the layer
// before it, so one operator runs instead of two (issue 18; docs/performance.md). For eval:
// y = (Wx + b − μ)·γ/√(σ²+ε) + β = W'x + b' with W' = W·s, b' = (b − μ)·s + β, s = γ/√(σ²+ε).
// The module's own parameters stay as they are (checkpoints never see folded weights); a
// folded copy is a snapshot, valid until the weights or running statistics change.
// Internal to src/model; includes torch.

#include <torch/torch.h>

namespace ego3dpose::model {

// A 2-d convolution, or transposed convolution (output_padding 0, the only form our networks
// use), with its weight and bias final (the bias always defined).
struct FoldedConv {
  torch::Tensor weight, bias;
  std::vector<int64_t> stride, padding;
  bool transposed = false;
  // The weight already in oneDNN's own layout (prepack_for_onednn), or undefined. oneDNN
  // reorders a plain weight on every call; for the largest ones that costs more than the
  // convolution (the paper decoder's conv_up3, 56 MB: 93 ms a call against 25 ms prepacked).
  torch::Tensor packed;
  bool defined() const { return weight.defined(); }
  torch::Tensor operator()(const torch::Tensor& x) const;
};

// Weights of at least this many elements are prepacked (16 MB of floats: the paper decoder's
// conv_up3 and conv_up2; measured no slower for conv_up2 and 10 % slower for the 11 MB conv_up1,
// whose 64×64 activations cost more to convert than its reorder, docs/performance.md).
inline constexpr int64_t kPrepackMinWeightElements = int64_t{4} << 20;

// Reorders a CPU convolution's weight for oneDNN once, when it is at least `min_elements` large
// and oneDNN is available; otherwise leaves it as it is. The result stays equal to the plain
// convolution's to float rounding.
void prepack_for_onednn(FoldedConv& conv, int64_t min_elements = kPrepackMinWeightElements);

struct FoldedLinear {
  torch::Tensor weight, bias;
  bool defined() const { return weight.defined(); }
  torch::Tensor operator()(const torch::Tensor& x) const;
};

// `bn` may be empty (the layer as it is, with a zero bias where it has none). The weights keep
// the layer's memory format (channels-last when to_channels_last ran first).
FoldedConv fold(const torch::nn::Conv2d& conv, const torch::nn::BatchNorm2d& bn);
FoldedConv fold(const torch::nn::ConvTranspose2d& deconv, const torch::nn::BatchNorm2d& bn);
FoldedLinear fold(const torch::nn::Linear& linear, const torch::nn::BatchNorm1d& bn);

}  // namespace ego3dpose::model
