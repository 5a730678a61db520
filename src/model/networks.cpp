#include <algorithm>
#include <optional>
#include <stdexcept>
#include <string>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace ego3dpose::model {

namespace F = torch::nn::functional;

namespace {

constexpr double kLeakySlope = 0.2;

torch::Tensor leaky(const torch::Tensor& x) {
  return F::leaky_relu(x, F::LeakyReLUFuncOptions().negative_slope(kLeakySlope));
}

torch::Tensor up2(const torch::Tensor& x) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .scale_factor(std::vector<double>{2.0, 2.0})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

torch::nn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad, bool bias) {
  return torch::nn::Conv2d(
      torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(bias));
}

std::array<int64_t, 3> widen(const std::array<int, 3>& a) {
  return {a[0], a[1], a[2]};
}
std::array<int64_t, 2> widen(const std::array<int, 2>& a) {
  return {a[0], a[1]};
}

torch::nn::Sequential make_layer(int64_t in, int64_t out, int64_t stride) {
  torch::nn::Sequential layer;
  layer->push_back(BasicBlock(in, out, stride));
  layer->push_back(BasicBlock(out, out, 1));
  return layer;
}

void kaiming_fan_in(torch::nn::Module& root, bool bn2d_uniform) {
  torch::NoGradGuard no_grad;
  for (auto& m : root.modules(/*include_self=*/false)) {
    torch::Tensor* weight = nullptr;
    torch::Tensor* bias = nullptr;
    if (auto* c = m->as<torch::nn::Conv2d>()) {
      weight = &c->weight;
      bias = &c->bias;
    } else if (auto* d = m->as<torch::nn::ConvTranspose2d>()) {
      weight = &d->weight;
      bias = &d->bias;
    } else if (auto* l = m->as<torch::nn::Linear>()) {
      weight = &l->weight;
      bias = &l->bias;
    } else if (auto* bn = m->as<torch::nn::BatchNorm2d>()) {
      // The released init matches only "BatchNorm2d" by class name; BatchNorm1d keeps 1/0.
      if (bn2d_uniform) {
        bn->weight.uniform_(0.02, 1.0);
        bn->bias.zero_();
      }
      continue;
    } else {
      continue;
    }
    torch::nn::init::kaiming_normal_(*weight, 0.0, torch::kFanIn, torch::kReLU);
    if (bias->defined()) bias->zero_();
  }
}

}  // namespace

// --- blocks ------------------------------------------------------------------------------------

ConvBlockImpl::ConvBlockImpl(int64_t in_channels, int64_t out_channels)
    : conv(register_module("conv",
                           ego3dpose::model::conv(in_channels, out_channels, 4, 2, 1, true))),
      bn(register_module("bn", torch::nn::BatchNorm2d(out_channels))) {}

torch::Tensor ConvBlockImpl::forward(const torch::Tensor& x) {
  if (folded.defined() && !is_training()) return leaky(folded(x));
  return leaky(bn(conv(x)));
}

DeconvBlockImpl::DeconvBlockImpl(int64_t in_channels, int64_t out_channels)
    : deconv(register_module("deconv", torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(
                                                                      in_channels, out_channels, 4)
                                                                      .stride(2)
                                                                      .padding(1)))),
      bn(register_module("bn", torch::nn::BatchNorm2d(out_channels))) {}

torch::Tensor DeconvBlockImpl::forward(const torch::Tensor& x) {
  if (folded.defined() && !is_training()) return leaky(folded(x));
  return leaky(bn(deconv(x)));
}

FcBlockImpl::FcBlockImpl(int64_t in_features, int64_t out_features)
    : fc(register_module("fc", torch::nn::Linear(in_features, out_features))),
      bn(register_module("bn", torch::nn::BatchNorm1d(out_features))) {}

torch::Tensor FcBlockImpl::forward(const torch::Tensor& x) {
  if (folded.defined() && !is_training()) return leaky(folded(x));
  return leaky(bn(fc(x)));
}

// --- ResNet-18 ---------------------------------------------------------------------------------

BasicBlockImpl::BasicBlockImpl(int64_t in_channels, int64_t out_channels, int64_t stride)
    : conv1(register_module("conv1", conv(in_channels, out_channels, 3, stride, 1, false))),
      conv2(register_module("conv2", conv(out_channels, out_channels, 3, 1, 1, false))),
      bn1(register_module("bn1", torch::nn::BatchNorm2d(out_channels))),
      bn2(register_module("bn2", torch::nn::BatchNorm2d(out_channels))) {
  if (stride != 1 || in_channels != out_channels) {
    downsample = register_module(
        "downsample", torch::nn::Sequential(conv(in_channels, out_channels, 1, stride, 0, false),
                                            torch::nn::BatchNorm2d(out_channels)));
  }
}

torch::Tensor BasicBlockImpl::forward(const torch::Tensor& x) {
  if (folded1.defined() && !is_training()) {
    // In place where the operand is this block's own fresh output (no autograd in eval use).
    torch::Tensor out = folded2(folded1(x).relu_());
    out.add_(folded_downsample.defined() ? folded_downsample(x) : x);
    return out.relu_();
  }
  torch::Tensor out = torch::relu(bn1(conv1(x)));
  out = bn2(conv2(out));
  out = out + (downsample ? downsample->forward(x) : x);
  return torch::relu(out);
}

ResNet18EncoderImpl::ResNet18EncoderImpl(const ResNet18Options& opts) : options(opts) {
  const int64_t w = options.width;
  conv1 = register_module("conv1", conv(3, w, 7, 2, 3, false));
  bn1 = register_module("bn1", torch::nn::BatchNorm2d(w));
  layer1 = register_module("layer1", make_layer(w, w, 1));
  layer2 = register_module("layer2", make_layer(w, 2 * w, 2));
  layer3 = register_module("layer3", make_layer(2 * w, 4 * w, 2));
  layer4 = register_module("layer4", make_layer(4 * w, 8 * w, 2));
  if (options.with_fc) fc = register_module("fc", torch::nn::Linear(8 * w, 1000));
  // torchvision's own initialisation (what `pretrained=False` gives): Kaiming-normal fan_out
  // for convs, BN 1/0. ImageNet weights, when a user has them, overwrite it.
  torch::NoGradGuard no_grad;
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* c = m->as<torch::nn::Conv2d>()) {
      torch::nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
    } else if (auto* bn = m->as<torch::nn::BatchNorm2d>()) {
      bn->weight.fill_(1.0);
      bn->bias.zero_();
    }
  }
}

ResNetFeatures ResNet18EncoderImpl::forward(const torch::Tensor& image) {
  torch::Tensor x =
      folded1.defined() && !is_training() ? folded1(image).relu_() : torch::relu(bn1(conv1(image)));
  ResNetFeatures f;
  f.layer0 = x;
  x = F::max_pool2d(x, F::MaxPool2dFuncOptions(3).stride(2).padding(1));
  f.layer1 = layer1->forward(x);
  f.layer2 = layer2->forward(f.layer1);
  f.layer3 = layer3->forward(f.layer2);
  f.layer4 = layer4->forward(f.layer3);
  return f;
}

// --- stereo decoder ----------------------------------------------------------------------------

StereoDecoderImpl::StereoDecoderImpl(const StereoDecoderOptions& opts) : options(opts) {
  const auto& in = options.in_channels;
  const auto& lat = options.lateral;
  const auto& up = options.up;
  layer1_1x1 = register_module("layer1_1x1", conv(in[0], lat[0], 1, 1, 0, true));
  layer2_1x1 = register_module("layer2_1x1", conv(in[1], lat[1], 1, 1, 0, true));
  layer3_1x1 = register_module("layer3_1x1", conv(in[2], lat[2], 1, 1, 0, true));
  layer4_1x1 = register_module("layer4_1x1", conv(in[3], lat[3], 1, 1, 0, true));
  conv_up3 = register_module("conv_up3", conv(lat[3] + lat[2], up[2], 3, 1, 1, true));
  conv_up2 = register_module("conv_up2", conv(up[2] + lat[1], up[1], 3, 1, 1, true));
  conv_up1 = register_module("conv_up1", conv(up[1] + lat[0], up[0], 3, 1, 1, true));
  conv_last = register_module("conv_last", conv(up[0], options.out_channels, 1, 1, 0, true));
  if (options.batchnorm) {
    bn_up3 = register_module("bn_up3", torch::nn::BatchNorm2d(up[2]));
    bn_up2 = register_module("bn_up2", torch::nn::BatchNorm2d(up[1]));
    bn_up1 = register_module("bn_up1", torch::nn::BatchNorm2d(up[0]));
  }
}

torch::Tensor StereoDecoderImpl::forward(const ResNetFeatures& left, const ResNetFeatures& right) {
  // Concatenation order is always [upsampled decoder feature, skip] (reference §5.2).
  const bool use_folded = folded_up3.defined() && !is_training();
  // conv_upK then bn_upK (where the decoder has them), or their folded form.
  const auto up = [use_folded](torch::nn::Conv2d& conv, torch::nn::BatchNorm2d& bn,
                               const FoldedConv& folded, const torch::Tensor& t) {
    if (use_folded) return folded(t);
    return bn ? bn->forward(conv(t)) : conv(t);
  };
  torch::Tensor x = torch::relu(layer4_1x1(torch::cat({left.layer4, right.layer4}, 1)));
  x = up2(x);
  torch::Tensor skip = torch::relu(layer3_1x1(torch::cat({left.layer3, right.layer3}, 1)));
  x = torch::relu(up(conv_up3, bn_up3, folded_up3, torch::cat({x, skip}, 1)));
  x = up2(x);
  skip = torch::relu(layer2_1x1(torch::cat({left.layer2, right.layer2}, 1)));
  x = torch::relu(up(conv_up2, bn_up2, folded_up2, torch::cat({x, skip}, 1)));
  x = up2(x);
  skip = torch::relu(layer1_1x1(torch::cat({left.layer1, right.layer1}, 1)));
  x = torch::relu(up(conv_up1, bn_up1, folded_up1, torch::cat({x, skip}, 1)));
  return conv_last(x);
}

HeatmapNetImpl::HeatmapNetImpl(const HeatmapNetOptions& opts) : options(opts) {
  const auto& c = options.config;
  const int64_t w = c.trunk_width;
  encoder = register_module("encoder", ResNet18Encoder(ResNet18Options{w, c.keep_unused_fc}));
  StereoDecoderOptions d;
  d.in_channels = {2 * w, 4 * w, 8 * w, 16 * w};
  d.lateral = {c.lateral[0], c.lateral[1], c.lateral[2], c.lateral[3]};
  d.up = {c.up[0], c.up[1], c.up[2]};
  d.out_channels = 2 * options.channels_per_view;
  d.batchnorm = c.decoder_batchnorm;
  decoder = register_module("decoder", StereoDecoder(d));
  init_heatmap_decoder(*decoder);
}

torch::Tensor HeatmapNetImpl::forward(const torch::Tensor& left, const torch::Tensor& right) {
  // Training: two calls, not one 2B batch: BatchNorm statistics per view, as the released code
  // (§5.1). Eval: one 2B batch, the same function, and libtorch sends a batch-1 3×3
  // convolution on a small map to its slow generic kernel but a batch of two to oneDNN
  // (docs/performance.md).
  if (!is_training()) {
    ResNetFeatures both = encoder->forward(torch::cat({left, right}, 0));
    const int64_t b = left.size(0);
    auto half = [b](const ResNetFeatures& f, int64_t first) {
      ResNetFeatures h;
      h.layer1 = f.layer1.narrow(0, first, b);
      h.layer2 = f.layer2.narrow(0, first, b);
      h.layer3 = f.layer3.narrow(0, first, b);
      h.layer4 = f.layer4.narrow(0, first, b);
      return h;
    };
    return decoder->forward(half(both, 0), half(both, b));
  }
  ResNetFeatures fl = encoder->forward(left);
  ResNetFeatures fr = encoder->forward(right);
  return decoder->forward(fl, fr);
}

// --- EgoGlass ----------------------------------------------------------------------------------

EgoGlassNetImpl::EgoGlassNetImpl(const EgoGlassNetOptions& opts) : options(opts) {
  const HeatmapNetConfig& t = options.trunk;
  const EgoGlassNetConfig& g = options.widths;
  const int64_t w = t.trunk_width;
  encoder = register_module("encoder", ResNet18Encoder(ResNet18Options{w, t.keep_unused_fc}));
  const auto& l = g.lateral;
  const auto& u = g.up;
  const auto& su = g.segmentation_up;
  layer1_1x1 = register_module("layer1_1x1", conv(w, l[1], 1, 1, 0, true));
  layer2_1x1 = register_module("layer2_1x1", conv(2 * w, l[2], 1, 1, 0, true));
  layer3_1x1 = register_module("layer3_1x1", conv(4 * w, l[3], 1, 1, 0, true));
  layer4_1x1 = register_module("layer4_1x1", conv(8 * w, l[4], 1, 1, 0, true));
  conv_up3 = register_module("conv_up3", conv(l[4] + l[3], u[2], 3, 1, 1, true));
  conv_up2 = register_module("conv_up2", conv(u[2] + l[2], u[1], 3, 1, 1, true));
  conv_up1 = register_module("conv_up1", conv(u[1] + l[1], u[0], 3, 1, 1, true));
  conv_last = register_module("conv_last", conv(u[0], options.heatmaps, 1, 1, 0, true));
  const int stages = g.body_part_stages;
  int64_t head_in = u[0];
  if (stages >= 1) {
    layer0_1x1 = register_module("layer0_1x1", conv(w, l[0], 1, 1, 0, true));
    conv_up0 = register_module("conv_up0", conv(u[0] + l[0], su[0], 3, 1, 1, true));
    head_in = su[0];
  }
  if (stages >= 2) {
    input_1x1 = register_module("input_1x1", conv(3, g.input_lateral, 1, 1, 0, true));
    conv_up_input =
        register_module("conv_up_input", conv(su[0] + g.input_lateral, su[1], 3, 1, 1, true));
    head_in = su[1];
  }
  conv_body_parts =
      register_module("conv_body_parts", conv(head_in, targets::kBodyParts, 1, 1, 0, true));
  if (t.decoder_batchnorm) {
    bn_up3 = register_module("bn_up3", torch::nn::BatchNorm2d(u[2]));
    bn_up2 = register_module("bn_up2", torch::nn::BatchNorm2d(u[1]));
    bn_up1 = register_module("bn_up1", torch::nn::BatchNorm2d(u[0]));
    if (stages >= 1) bn_up0 = register_module("bn_up0", torch::nn::BatchNorm2d(su[0]));
    if (stages >= 2) bn_up_input = register_module("bn_up_input", torch::nn::BatchNorm2d(su[1]));
  }
  if (t.keep_unused_fc) {
    // Defined by the released network at full resolution and never run (§5.5).
    register_module("conv_original_size0", conv(3, 64, 3, 1, 1, true));
    register_module("conv_original_size1", conv(64, 64, 3, 1, 1, true));
    register_module("conv_original_size2", conv(64 + 128, 64, 3, 1, 1, true));
  }
  // Decoder-only initialisation (§5.6), the trunk keeps torchvision's; with BatchNorm, small
  // heads as in the stereo decoder (init_heatmap_decoder).
  for (const auto& child : named_children()) {
    if (child.key() != "encoder") kaiming_fan_in(*child.value(), false);
  }
  if (t.decoder_batchnorm) {
    torch::NoGradGuard no_grad;
    for (torch::nn::Conv2d* head : {&conv_last, &conv_body_parts}) {
      torch::nn::init::normal_((*head)->weight, 0.0, 1e-3);
      (*head)->bias.zero_();
    }
  }
}

EgoGlassOutput EgoGlassNetImpl::forward(const torch::Tensor& image, bool body_parts) {
  // convrelu with the optional BatchNorm of the conv_upK layers.
  const auto up = [](torch::nn::Conv2d& c, torch::nn::BatchNorm2d& bn, const torch::Tensor& x) {
    return torch::relu(bn ? bn->forward(c(x)) : c(x));
  };
  const auto lateral = [](torch::nn::Conv2d& c, const torch::Tensor& x) {
    return torch::relu(c(x));
  };
  const ResNetFeatures f = encoder->forward(image);
  torch::Tensor x = up2(lateral(layer4_1x1, f.layer4));
  x = up2(up(conv_up3, bn_up3, torch::cat({x, lateral(layer3_1x1, f.layer3)}, 1)));
  x = up2(up(conv_up2, bn_up2, torch::cat({x, lateral(layer2_1x1, f.layer2)}, 1)));
  x = up(conv_up1, bn_up1, torch::cat({x, lateral(layer1_1x1, f.layer1)}, 1));
  EgoGlassOutput out;
  out.heatmaps = conv_last(x);
  if (body_parts) {
    if (conv_up0) x = up(conv_up0, bn_up0, torch::cat({up2(x), lateral(layer0_1x1, f.layer0)}, 1));
    if (conv_up_input) {
      x = up(conv_up_input, bn_up_input, torch::cat({up2(x), lateral(input_1x1, image)}, 1));
    }
    out.body_parts = conv_body_parts(x);
  }
  return out;
}

// --- autoencoder parts -------------------------------------------------------------------------

HeatmapEncoderImpl::HeatmapEncoderImpl(const HeatmapEncoderOptions& opts) : options(opts) {
  conv1 = register_module("conv1", ConvBlock(options.in_channels, options.conv[0]));
  conv2 = register_module("conv2", ConvBlock(options.conv[0], options.conv[1]));
  conv3 = register_module("conv3", ConvBlock(options.conv[1], options.conv[2]));
  const int64_t s = options.heatmap_size / 8;
  fc1 = register_module("fc1", FcBlock(options.conv[2] * s * s, options.fc[0]));
  fc2 = register_module("fc2", FcBlock(options.fc[0], options.fc[1]));
  fc3 = register_module("fc3", FcBlock(options.fc[1], options.out_features));
}

torch::Tensor HeatmapEncoderImpl::forward(const torch::Tensor& x) {
  torch::Tensor h = conv3(conv2(conv1(x)));
  h = h.flatten(1);  // C-order: channel, row, col
  return fc3(fc2(fc1(h)));
}

MlpImpl::MlpImpl(int64_t in_features, std::vector<int64_t> hidden, int64_t out_features) {
  blocks = register_module("blocks", torch::nn::Sequential());
  int64_t in = in_features;
  for (int64_t h : hidden) {
    blocks->push_back(FcBlock(in, h));
    in = h;
  }
  out = register_module("out", torch::nn::Linear(in, out_features));
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  return out(blocks->forward(x));
}

HeatmapReconstructorImpl::HeatmapReconstructorImpl(const HeatmapReconstructorOptions& opts)
    : options(opts) {
  const int64_t s = options.heatmap_size / 8;
  fc1 = register_module("fc1", FcBlock(options.latent, options.fc[1]));
  fc2 = register_module("fc2", FcBlock(options.fc[1], options.fc[0]));
  fc3 = register_module("fc3", FcBlock(options.fc[0], options.conv[2] * s * s));
  deconv1 = register_module("deconv1", DeconvBlock(options.conv[2], options.conv[1]));
  deconv2 = register_module("deconv2", DeconvBlock(options.conv[1], options.conv[0]));
  deconv3 = register_module("deconv3", DeconvBlock(options.conv[0], options.out_channels));
}

torch::Tensor HeatmapReconstructorImpl::forward(const torch::Tensor& z) {
  const int64_t s = options.heatmap_size / 8;
  torch::Tensor h = fc3(fc2(fc1(z))).view({z.size(0), options.conv[2], s, s});
  return deconv3(deconv2(deconv1(h)));
}

StereoMatcherImpl::StereoMatcherImpl(const StereoMatcherOptions& opts) : options(opts) {
  HeatmapEncoderOptions e;
  e.in_channels = options.in_channels;
  e.heatmap_size = options.heatmap_size;
  e.conv = options.conv;
  e.fc = options.fc;
  e.out_features = options.latent;
  trunk = register_module("trunk", HeatmapEncoder(e));
  mlp = register_module("mlp", Mlp(options.latent, std::vector<int64_t>{options.mlp, options.mlp},
                                   options.out_per_row));
}

torch::Tensor StereoMatcherImpl::forward(const torch::Tensor& folded) {
  const int64_t batch = folded.size(0) / options.rows_per_sample;
  return mlp(trunk(folded)).reshape({batch, options.rows_per_sample * options.out_per_row});
}

// --- autoencoder -------------------------------------------------------------------------------

Ego3DAutoencoderImpl::Ego3DAutoencoderImpl(const ModelConfig& config)
    : parts(variant_parts(config.variant)),
      num_joints(config.num_joints()),
      num_heatmaps(config.num_heatmaps()),
      num_limbs(config.num_limbs()),
      pe_maps_per_limb(config.pe_maps_per_limb()),
      heatmap_size(config.heatmap_size()) {
  const AutoencoderConfig& a = config.autoencoder;
  int64_t pose_in = 0;
  if (parts.heatmap_encoder) {
    const int64_t in = 2 * num_heatmaps + (parts.encoder_sees_pe ? 2 * config.num_pe_maps() : 0);
    HeatmapEncoderOptions e;
    e.in_channels = in;
    e.heatmap_size = heatmap_size;
    e.conv = widen(a.conv);
    e.fc = widen(a.fc);
    e.out_features = a.latent;
    encoder = register_module("encoder", HeatmapEncoder(e));
    HeatmapReconstructorOptions r;
    r.latent = a.latent;
    r.heatmap_size = heatmap_size;
    r.conv = widen(a.conv);
    r.fc = widen(a.fc);
    r.out_channels = in;
    reconstructor = register_module("reconstructor", HeatmapReconstructor(r));
    pose_in += a.latent;
  }
  StereoMatcherOptions m;
  m.heatmap_size = heatmap_size;
  m.conv = widen(a.matcher_conv);
  m.fc = widen(a.matcher_fc);
  m.latent = a.matcher_latent;
  m.mlp = a.matcher_mlp;
  if (parts.stereo_matcher) {
    // Each limb's maps of both views: two joint heatmaps each, or its PE maps.
    m.in_channels = parts.matcher_on_joints ? 4 : 2 * pe_maps_per_limb;
    m.rows_per_sample = num_limbs;
    m.out_per_row = 3;
    matcher = register_module("matcher", StereoMatcher(m));
    pose_in += 3 * num_limbs;
  }
  if (parts.orientation_decoder) {
    // One network for all limbs at once (the paper gives no widths: the matcher's, with the
    // latent and MLP widened for L limbs; docs/model.md).
    m.in_channels = 2 * config.num_pe_maps();
    m.rows_per_sample = 1;
    m.out_per_row = 3 * num_limbs;
    m.latent = a.matcher_latent * num_limbs;
    m.mlp = a.matcher_mlp * 4;
    orientation_decoder = register_module("orientation_decoder", StereoMatcher(m));
    pose_in += 3 * num_limbs;
  }
  if (parts.matcher_on_joints) {
    // Joint j's heatmap channel is its position in heatmap_joints(); right view after left.
    const Skeleton& sk = config.skeleton();
    const auto& hj = sk.heatmap_joints();
    auto channel_of = [&](int joint) -> int64_t {
      for (size_t i = 0; i < hj.size(); ++i) {
        if (hj[i] == joint) return static_cast<int64_t>(i);
      }
      throw std::invalid_argument("variant b+sm: limb joint '" + sk.joint(joint).name +
                                  "' has no joint heatmap in joint set '" + sk.name() + "'");
    };
    std::vector<int64_t> idx;
    for (const Limb& limb : sk.limbs()) {
      const int64_t p = channel_of(limb.parent);
      const int64_t c = channel_of(limb.child);
      idx.insert(idx.end(), {p, c, num_heatmaps + p, num_heatmaps + c});
    }
    limb_joint_channels = torch::tensor(idx, torch::kLong);
  }
  pose_decoder = register_module(
      "pose_decoder",
      Mlp(pose_in, std::vector<int64_t>{a.pose_hidden, a.pose_hidden}, 3 * num_joints));
  pose_mean = register_buffer(kPoseMeanBuffer, torch::zeros({num_joints, 3}));
  pose_std = register_buffer(kPoseStdBuffer, torch::ones({num_joints, 3}));
  init_autoencoder(*this);
  // Not in the reference: a zero last layer puts every variant's first prediction at the mean
  // pose instead of at Kaiming noise around it (the standardised targets are zero-mean), so the
  // first steps learn the pose rather than undo the noise (issue 15: the reference init's first
  // MPJPE was ~1,630 mm against ~240 mm for the mean pose).
  torch::NoGradGuard no_grad;
  pose_decoder->out->weight.zero_();
  pose_decoder->out->bias.zero_();
}

void Ego3DAutoencoderImpl::set_pose_statistics(const torch::Tensor& mean,
                                               const torch::Tensor& std) {
  if (mean.sizes() != pose_mean.sizes() || std.sizes() != pose_std.sizes()) {
    throw std::invalid_argument("pose statistics must be (" + std::to_string(num_joints) +
                                ", 3) per coordinate");
  }
  torch::NoGradGuard no_grad;
  pose_mean.copy_(mean);
  pose_std.copy_(std);
}

bool Ego3DAutoencoderImpl::has_pose_statistics() const {
  return !(pose_mean.eq(0).all().item<bool>() && pose_std.eq(1).all().item<bool>());
}

torch::Tensor Ego3DAutoencoderImpl::encoder_input(const torch::Tensor& joint,
                                                  const torch::Tensor& pe) const {
  if (parts.encoder_sees_pe) return torch::cat({joint, pe}, 1);
  return joint;
}

torch::Tensor Ego3DAutoencoderImpl::fold_limbs(const torch::Tensor& joint,
                                               const torch::Tensor& pe) const {
  const int64_t h = heatmap_size;
  if (parts.matcher_on_joints) {
    const int64_t batch = joint.size(0);
    return joint.index_select(1, limb_joint_channels.to(joint.device()))
        .reshape({batch * num_limbs, 4, h, h});
  }
  // One group of L limbs per map kind and view, e.g. [L cos, L sin, R cos, R sin] × L limbs
  // → (B, L, 4, H, W) → (B·L, 4, H, W).
  const int64_t batch = pe.size(0);
  const int64_t groups = 2 * pe_maps_per_limb;
  return pe.reshape({batch, groups, num_limbs, h, h})
      .permute({0, 2, 1, 3, 4})
      .reshape({batch * num_limbs, groups, h, h});
}

AutoencoderOutput Ego3DAutoencoderImpl::forward(const torch::Tensor& joint, const torch::Tensor& pe,
                                                bool reconstruct) {
  AutoencoderOutput out;
  const int64_t batch = joint.defined() ? joint.size(0) : pe.size(0);
  std::vector<torch::Tensor> decoder_in;
  if (parts.heatmap_encoder) {
    out.latent = encoder->forward(encoder_input(joint, pe));
    decoder_in.push_back(out.latent);
    if (reconstruct) out.reconstruction = reconstructor->forward(out.latent);
  }
  if (parts.stereo_matcher) {
    out.limb_rot = matcher->forward(fold_limbs(joint, pe));
  } else if (parts.orientation_decoder) {
    out.limb_rot = orientation_decoder->forward(pe);
  }
  // The pose loss must not reach the limb path: it is trained by the orientation loss alone.
  if (out.limb_rot.defined()) decoder_in.push_back(out.limb_rot.detach());
  const torch::Tensor standardised =
      pose_decoder->forward(torch::cat(decoder_in, 1)).view({batch, num_joints, 3});
  out.pose = standardised * pose_std + pose_mean;
  return out;
}

// --- whole model -------------------------------------------------------------------------------

Ego3DPoseNetImpl::Ego3DPoseNetImpl(const ModelConfig& cfg)
    : config(cfg), parts(variant_parts(cfg.variant)) {
  config.validate();
  const int64_t nh = config.num_heatmaps();
  const int64_t pe = config.num_pe_maps();
  if (parts.per_view_heatmap_nets) {
    const EgoGlassNetOptions o{config.heatmap, config.egoglass, nh};
    left_net = register_module("heatmap_left", EgoGlassNet(o));
    right_net = register_module("heatmap_right", EgoGlassNet(o));
  } else if (config.shared_heatmap_net) {
    const int64_t k = (parts.joint_heatmaps ? nh : 0) + (parts.pe_heatmaps ? pe : 0);
    shared_net =
        register_module("heatmap_shared", HeatmapNet(HeatmapNetOptions{config.heatmap, k}));
  } else {
    if (parts.joint_heatmaps) {
      joint_net = register_module("heatmap_j", HeatmapNet(HeatmapNetOptions{config.heatmap, nh}));
    }
    if (parts.pe_heatmaps) {
      pe_net = register_module("heatmap_p", HeatmapNet(HeatmapNetOptions{config.heatmap, pe}));
    }
  }
  if (config.lifter.enabled) {
    lifter = register_module(
        "lifter", GeometricLifter(config.lifter, nh, config.num_joints(), config.image_size));
  } else {
    autoencoder = register_module("autoencoder", Ego3DAutoencoder(config));
  }
  set_mirror_average(config.lifter.mirror_average);
}

void Ego3DPoseNetImpl::set_mirror_average(bool on) {
  if (on && !parts.joint_heatmaps) {
    throw std::invalid_argument("mirror_average needs joint heatmaps; variant '" +
                                to_string(config.variant) + "' has none");
  }
  mirrored_heatmaps = on ? mirrored_heatmap_order(config.skeleton()) : std::vector<int64_t>{};
  mirrored_joints = on ? mirrored_joint_order(config.skeleton()) : std::vector<int64_t>{};
  config.lifter.mirror_average = on;
}

void Ego3DPoseNetImpl::heatmaps(const torch::Tensor& left, const torch::Tensor& right,
                                torch::Tensor& joint, torch::Tensor& pe) {
  joint = torch::Tensor();
  pe = torch::Tensor();
  if (left_net) {
    joint = torch::cat(
        {left_net->forward(left, false).heatmaps, right_net->forward(right, false).heatmaps}, 1);
    return;
  }
  if (shared_net) {
    torch::Tensor out = shared_net->forward(left, right);
    const int64_t k = shared_net->options.channels_per_view;
    const int64_t nj = parts.joint_heatmaps ? config.num_heatmaps() : 0;
    if (parts.joint_heatmaps) {
      joint = torch::cat({out.slice(1, 0, nj), out.slice(1, k, k + nj)}, 1);
    }
    if (parts.pe_heatmaps) pe = torch::cat({out.slice(1, nj, k), out.slice(1, k + nj, 2 * k)}, 1);
    return;
  }
  if (joint_net) joint = joint_net->forward(left, right);
  if (pe_net) pe = pe_net->forward(left, right);
}

void Ego3DPoseNetImpl::heatmaps_and_body_parts(const torch::Tensor& left,
                                               const torch::Tensor& right, torch::Tensor& joint,
                                               torch::Tensor& body_parts) {
  if (!left_net) {
    throw std::logic_error("heatmaps_and_body_parts: variant '" + to_string(config.variant) +
                           "' has no body-part branch");
  }
  const EgoGlassOutput l = left_net->forward(left, true);
  const EgoGlassOutput r = right_net->forward(right, true);
  joint = torch::cat({l.heatmaps, r.heatmaps}, 1);
  body_parts = torch::cat({l.body_parts, r.body_parts}, 1);
}

void Ego3DPoseNetImpl::stage1(const torch::Tensor& left, const torch::Tensor& right,
                              torch::Tensor& joint, torch::Tensor& pe) {
  if (config.lifter.mirror_average) {
    mirror_averaged_heatmaps(left, right, joint, pe);
  } else {
    heatmaps(left, right, joint, pe);
  }
}

void Ego3DPoseNetImpl::mirror_averaged_heatmaps(const torch::Tensor& left,
                                                const torch::Tensor& right, torch::Tensor& joint,
                                                torch::Tensor& pe, torch::Tensor* mirrored) {
  // The mirror image of a pair: each image flipped left-right, and the flipped right image is
  // the new left view. One batch of 2B holds the pair and its mirror image.
  if (mirrored_heatmaps.empty()) {
    throw std::logic_error("mirror_averaged_heatmaps: call set_mirror_average(true) first");
  }
  const int64_t b = left.size(0);
  torch::Tensor both_joint, both_pe;
  heatmaps(torch::cat({left, right.flip({3})}, 0), torch::cat({right, left.flip({3})}, 0),
           both_joint, both_pe);
  if (!both_joint.defined()) {
    throw std::logic_error("mirror_averaged_heatmaps: the variant has no joint heatmaps");
  }
  const int64_t nh = both_joint.size(1) / 2;
  const torch::Tensor order = torch::tensor(mirrored_heatmaps, torch::kLong).to(left.device());
  const torch::Tensor mirror = both_joint.narrow(0, b, b);
  // Back to the pair: the mirror image's second view is the left image, its first the right;
  // each map flipped back and its joint taken from the left/right partner's channel.
  const torch::Tensor back = torch::cat({mirror.narrow(1, nh, nh).index_select(1, order),
                                         mirror.narrow(1, 0, nh).index_select(1, order)},
                                        1)
                                 .flip({3});
  joint = 0.5 * (both_joint.narrow(0, 0, b) + back);
  pe = both_pe.defined() ? both_pe.narrow(0, 0, b) : torch::Tensor();
  if (mirrored != nullptr) *mirrored = back;
}

void mirror_keypoints(const torch::Tensor& uv, const torch::Tensor& confidence,
                      const std::vector<int64_t>& heatmap_order, int64_t image_size,
                      torch::Tensor& mirrored_uv, torch::Tensor& mirrored_confidence) {
  const torch::Tensor order = torch::tensor(heatmap_order, torch::kLong).to(uv.device());
  const auto last = static_cast<double>(image_size - 1);
  // The mirror image's view v is the other view flipped: u → S − 1 − u, joints from partners.
  auto view_of_mirror = [&](int64_t source_view) {
    torch::Tensor m = uv.select(1, source_view).index_select(1, order).clone();
    m.select(-1, 0).mul_(-1.0).add_(last);
    return m;
  };
  mirrored_uv = torch::stack({view_of_mirror(1), view_of_mirror(0)}, 1);
  mirrored_confidence = torch::stack({confidence.select(1, 1).index_select(1, order),
                                      confidence.select(1, 0).index_select(1, order)},
                                     1);
}

torch::Tensor mirror_pose(const torch::Tensor& pose, const std::vector<int64_t>& joint_order,
                          const torch::Tensor& right_origin) {
  const torch::Tensor order = torch::tensor(joint_order, torch::kLong).to(pose.device());
  const torch::Tensor n = (right_origin / right_origin.norm().clamp_min(1e-9)).to(pose.dtype());
  const torch::Tensor p = pose.index_select(1, order);
  return p - 2.0 * (p * n).sum(-1, true) * n;  // reflected through the plane ⟂ n
}

torch::Tensor Ego3DPoseNetImpl::mirror_averaged_lift(const torch::Tensor& uv,
                                                     const torch::Tensor& confidence,
                                                     const torch::Tensor& context) {
  if (mirrored_joints.empty()) {
    throw std::logic_error("mirror_averaged_lift: call set_mirror_average(true) first");
  }
  torch::Tensor mirrored_uv, mirrored_confidence;
  // Windows (B, T, …) are mirrored frame by frame.
  const bool windows = uv.dim() == 5;
  mirror_keypoints(windows ? uv.flatten(0, 1) : uv, windows ? confidence.flatten(0, 1) : confidence,
                   mirrored_heatmaps, config.image_size, mirrored_uv, mirrored_confidence);
  mirrored_uv = mirrored_uv.view(uv.sizes());
  mirrored_confidence = mirrored_confidence.view(confidence.sizes());
  const int64_t b = uv.size(0);
  torch::Tensor both_contexts;
  if (context.defined()) {
    torch::Tensor mirrored_context = context.clone();
    if (config.lifter.gravity_input) {  // down comes first (lifter_context_row)
      const torch::Tensor n =
          (lifter->right_origin / lifter->right_origin.norm().clamp_min(1e-9)).to(context.dtype());
      const torch::Tensor down = context.narrow(1, 0, 3);
      mirrored_context.narrow(1, 0, 3).copy_(down - 2.0 * (down * n).sum(-1, true) * n);
    }
    both_contexts = torch::cat({context, mirrored_context}, 0);
  }
  const torch::Tensor poses =
      lifter->forward(torch::cat({uv, mirrored_uv}, 0),
                      torch::cat({confidence, mirrored_confidence}, 0), both_contexts);
  const torch::Tensor back =
      mirror_pose(poses.narrow(0, b, b), mirrored_joints, lifter->right_origin);
  return 0.5 * (poses.narrow(0, 0, b) + back);
}

torch::Tensor Ego3DPoseNetImpl::lift(const torch::Tensor& uv, const torch::Tensor& confidence,
                                     const torch::Tensor& context) {
  const torch::Tensor pose = config.lifter.mirror_average
                                 ? mirror_averaged_lift(uv, confidence, context)
                                 : lifter->forward(uv, confidence, context);
  return pose / config.normalisation.pose_unit_m;
}

Ego3DPoseOutput Ego3DPoseNetImpl::forward(const torch::Tensor& left, const torch::Tensor& right,
                                          bool reconstruct) {
  Ego3DPoseOutput out;
  stage1(left, right, out.joint_heatmaps, out.pe_heatmaps);
  if (lifter) {
    heatmap_keypoints(out.joint_heatmaps, config.image_size, config.lifter.peak_window,
                      out.keypoints_uv, out.keypoint_confidence);
    out.stage2.pose = lift(out.keypoints_uv, out.keypoint_confidence);
    return out;
  }
  out.stage2 = autoencoder->forward(out.joint_heatmaps, out.pe_heatmaps, reconstruct);
  return out;
}

std::vector<torch::nn::Module*> Ego3DPoseNetImpl::heatmap_modules() {
  std::vector<torch::nn::Module*> m;
  for (HeatmapNet* net : {&joint_net, &pe_net, &shared_net}) {
    if (*net) m.push_back(net->get());
  }
  for (EgoGlassNet* net : {&left_net, &right_net}) {
    if (*net) m.push_back(net->get());
  }
  return m;
}

namespace {

// A joint's left/right partner by name (`_l` ↔ `_r`), itself for a centre joint.
std::string partner_name(const std::string& name) {
  std::string partner = name;
  const bool sided =
      name.size() > 2 && name[name.size() - 2] == '_' && (name.back() == 'l' || name.back() == 'r');
  if (sided) partner.back() = name.back() == 'l' ? 'r' : 'l';
  return partner;
}

}  // namespace

std::vector<int64_t> mirrored_heatmap_order(const Skeleton& skeleton) {
  const std::vector<int>& joints = skeleton.heatmap_joints();
  std::vector<int64_t> order;
  order.reserve(joints.size());
  for (int j : joints) {
    const std::string name = partner_name(skeleton.joint(j).name);
    const std::optional<int> partner = skeleton.find(name);
    const auto it = partner ? std::find(joints.begin(), joints.end(), *partner) : joints.end();
    if (it == joints.end()) {
      throw std::invalid_argument("skeleton '" + skeleton.name() + "': joint '" +
                                  skeleton.joint(j).name + "' has no mirror partner '" + name +
                                  "' among the heatmap joints");
    }
    order.push_back(it - joints.begin());
  }
  return order;
}

std::vector<int64_t> mirrored_joint_order(const Skeleton& skeleton) {
  std::vector<int64_t> order;
  order.reserve(static_cast<size_t>(skeleton.num_joints()));
  for (int j = 0; j < skeleton.num_joints(); ++j)
    order.push_back(skeleton.index_of(partner_name(skeleton.joint(j).name)));
  return order;
}

void init_heatmap_decoder(torch::nn::Module& decoder) {
  kaiming_fan_in(decoder, false);
  // With BatchNorm the last layer's input has unit variance, and Kaiming-initialised maps would
  // start at an MSE of ~1 against targets of ~1e-3; SimpleBaselines' small output init instead.
  if (auto* d = decoder.as<StereoDecoderImpl>(); d != nullptr && d->options.batchnorm) {
    torch::NoGradGuard no_grad;
    torch::nn::init::normal_(d->conv_last->weight, 0.0, 1e-3);
    d->conv_last->bias.zero_();
  }
}
void init_autoencoder(torch::nn::Module& autoencoder) {
  kaiming_fan_in(autoencoder, true);
}

void fold_batchnorm(torch::nn::Module& root) {
  for (const auto& m : root.modules(/*include_self=*/true)) {
    if (auto* b = m->as<BasicBlockImpl>()) {
      b->folded1 = fold(b->conv1, b->bn1);
      b->folded2 = fold(b->conv2, b->bn2);
      prepack_for_onednn(b->folded1);
      prepack_for_onednn(b->folded2);
      if (b->downsample) {
        const auto& d = b->downsample;  // Sequential(conv 1×1, BatchNorm2d)
        b->folded_downsample =
            fold(torch::nn::Conv2d(std::dynamic_pointer_cast<torch::nn::Conv2dImpl>(d->ptr(0))),
                 torch::nn::BatchNorm2d(
                     std::dynamic_pointer_cast<torch::nn::BatchNorm2dImpl>(d->ptr(1))));
      }
    } else if (auto* e = m->as<ResNet18EncoderImpl>()) {
      e->folded1 = fold(e->conv1, e->bn1);
    } else if (auto* d = m->as<StereoDecoderImpl>()) {
      d->folded_up3 = fold(d->conv_up3, d->bn_up3);
      d->folded_up2 = fold(d->conv_up2, d->bn_up2);
      d->folded_up1 = fold(d->conv_up1, d->bn_up1);
      for (FoldedConv* f : {&d->folded_up3, &d->folded_up2, &d->folded_up1})
        prepack_for_onednn(*f);
    } else if (auto* c = m->as<ConvBlockImpl>()) {
      c->folded = fold(c->conv, c->bn);
    } else if (auto* t = m->as<DeconvBlockImpl>()) {
      t->folded = fold(t->deconv, t->bn);
    } else if (auto* f = m->as<FcBlockImpl>()) {
      f->folded = fold(f->fc, f->bn);
    } else if (auto* l = m->as<GeometricLifterImpl>()) {
      l->fold_batchnorm();
    }
  }
}

void to_channels_last(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (auto& p : module.parameters(true)) {
    if (p.dim() == 4) p.set_data(p.contiguous(at::MemoryFormat::ChannelsLast));
  }
  for (auto& b : module.buffers(true)) {
    if (b.dim() == 4) b.set_data(b.contiguous(at::MemoryFormat::ChannelsLast));
  }
}

void set_inference_float_mode() {
  at::globalContext().setFlushDenormal(true);
}

int64_t count_parameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters(/*recurse=*/true))
    n += p.numel();
  return n;
}

}  // namespace ego3dpose::model
