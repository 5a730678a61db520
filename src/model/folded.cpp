#include <ego3dpose/model/nn/folded.hpp>

namespace ego3dpose::model {

namespace {

// s = γ/√(σ²+ε) and the shift β − μ·s, in double (the fold then rounds once).
template <typename BatchNorm>
std::pair<torch::Tensor, torch::Tensor> scale_and_shift(const BatchNorm& bn, int64_t channels,
                                                        const torch::TensorOptions& like) {
  const auto opts = like.dtype(torch::kDouble);
  if (!bn) return {torch::ones({channels}, opts), torch::zeros({channels}, opts)};
  const auto& o = bn->options;
  if (!o.track_running_stats()) {
    throw std::invalid_argument("BatchNorm fold: a BatchNorm without running statistics");
  }
  torch::Tensor scale = (bn->running_var.to(torch::kDouble) + o.eps()).rsqrt();
  torch::Tensor shift = -bn->running_mean.to(torch::kDouble) * scale;
  if (o.affine()) {
    const torch::Tensor gamma = bn->weight.to(torch::kDouble);
    scale = scale * gamma;
    shift = shift * gamma + bn->bias.to(torch::kDouble);
  }
  return {scale, shift};
}

// W·s along `out_dim`, b·s + shift, both back in the layer's dtype and layout.
std::pair<torch::Tensor, torch::Tensor> fold_into(const torch::Tensor& weight,
                                                  const torch::Tensor& bias, int64_t out_dim,
                                                  const torch::Tensor& scale,
                                                  const torch::Tensor& shift) {
  std::vector<int64_t> shape(static_cast<size_t>(weight.dim()), 1);
  shape[static_cast<size_t>(out_dim)] = scale.size(0);
  const torch::Tensor w = (weight.to(torch::kDouble) * scale.view(shape))
                              .to(weight.scalar_type())
                              .contiguous(weight.suggest_memory_format());
  const torch::Tensor b0 = bias.defined() ? bias.to(torch::kDouble) : torch::zeros_like(scale);
  return {w, (b0 * scale + shift).to(weight.scalar_type())};
}

std::vector<int64_t> to_vector(at::IntArrayRef a) {
  return {a.begin(), a.end()};
}

// Stride and explicit padding of a plain convolution (the only kind our networks have).
void check_plain(const torch::nn::detail::ConvNdOptions<2>& o, const char* what) {
  const bool plain = o.groups() == 1 && (*o.dilation())[0] == 1 && (*o.dilation())[1] == 1 &&
                     (*o.output_padding())[0] == 0 && (*o.output_padding())[1] == 0 &&
                     c10::holds_alternative<torch::ExpandingArray<2>>(o.padding()) &&
                     c10::holds_alternative<torch::enumtype::kZeros>(o.padding_mode());
  if (!plain) {
    throw std::invalid_argument(std::string("BatchNorm fold: ") + what +
                                " is grouped, dilated, output-padded or not zero-padded");
  }
}

template <typename Layer>
FoldedConv fold_conv(const Layer& layer, const torch::nn::BatchNorm2d& bn, int64_t out_dim,
                     const char* what) {
  torch::NoGradGuard no_grad;
  const auto& o = layer->options;
  check_plain(o, what);
  const auto [scale, shift] =
      scale_and_shift(bn, layer->weight.size(out_dim), layer->weight.options());
  FoldedConv f;
  std::tie(f.weight, f.bias) = fold_into(layer->weight, layer->bias, out_dim, scale, shift);
  f.transposed = o.transposed();
  f.stride = to_vector(*o.stride());
  f.padding = to_vector(*c10::get<torch::ExpandingArray<2>>(o.padding()));
  return f;
}

}  // namespace

torch::Tensor FoldedConv::operator()(const torch::Tensor& x) const {
  if (transposed) return at::conv_transpose2d(x, weight, bias, stride, padding);
  if (packed.defined() && x.device().is_cpu() && x.scalar_type() == torch::kFloat) {
    // oneDNN's own tensors in and out; the activation goes back to the caller's layout.
    const torch::Tensor y = at::mkldnn_convolution(x.contiguous().to_mkldnn(), packed, bias,
                                                   padding, stride, {1, 1}, 1);
    return y.to_dense().contiguous(x.suggest_memory_format());
  }
  return at::conv2d(x, weight, bias, stride, padding);
}

void prepack_for_onednn(FoldedConv& conv, int64_t min_elements) {
  if (!conv.defined() || conv.transposed || !conv.weight.device().is_cpu() ||
      conv.weight.scalar_type() != torch::kFloat || conv.weight.numel() < min_elements ||
      !at::hasMKLDNN()) {
    return;
  }
  torch::NoGradGuard no_grad;
  conv.packed = at::mkldnn_reorder_conv2d_weight(conv.weight.contiguous().to_mkldnn(), conv.padding,
                                                 conv.stride, {1, 1}, 1);
}

torch::Tensor FoldedLinear::operator()(const torch::Tensor& x) const {
  return at::addmm(bias, x, weight.t());
}

FoldedConv fold(const torch::nn::Conv2d& conv, const torch::nn::BatchNorm2d& bn) {
  return fold_conv(conv, bn, 0, "a convolution");
}

FoldedConv fold(const torch::nn::ConvTranspose2d& deconv, const torch::nn::BatchNorm2d& bn) {
  // A transposed convolution's weight is (in, out, kh, kw): the output channel is dimension 1.
  return fold_conv(deconv, bn, 1, "a transposed convolution");
}

FoldedLinear fold(const torch::nn::Linear& linear, const torch::nn::BatchNorm1d& bn) {
  torch::NoGradGuard no_grad;
  const auto [scale, shift] = scale_and_shift(bn, linear->weight.size(0), linear->weight.options());
  FoldedLinear f;
  std::tie(f.weight, f.bias) = fold_into(linear->weight, linear->bias, 0, scale, shift);
  return f;
}

}  // namespace ego3dpose::model
