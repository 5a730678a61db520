#include <cmath>
#include <stdexcept>

#include <ego3dpose/model/nn/geometric_lifter.hpp>

namespace ego3dpose::model {

namespace {

// Linear → BatchNorm → ReLU → Dropout, twice, plus the input (Martinez et al.'s block).
struct ResidualBlockImpl : torch::nn::Module {
  ResidualBlockImpl(int64_t width, double dropout)
      : fc1(register_module("fc1", torch::nn::Linear(width, width))),
        bn1(register_module("bn1", torch::nn::BatchNorm1d(width))),
        fc2(register_module("fc2", torch::nn::Linear(width, width))),
        bn2(register_module("bn2", torch::nn::BatchNorm1d(width))),
        drop(register_module("drop", torch::nn::Dropout(dropout))) {}
  torch::Tensor forward(const torch::Tensor& x) {
    if (folded1.defined() && !is_training()) return x + folded2(folded1(x).relu_()).relu_();
    torch::Tensor h = drop(torch::relu(bn1(fc1(x))));
    h = drop(torch::relu(bn2(fc2(h))));
    return x + h;
  }
  torch::nn::Linear fc1{nullptr};
  torch::nn::BatchNorm1d bn1{nullptr};
  torch::nn::Linear fc2{nullptr};
  torch::nn::BatchNorm1d bn2{nullptr};
  torch::nn::Dropout drop{nullptr};
  FoldedLinear folded1, folded2;  // fc + bn, GeometricLifterImpl::fold_batchnorm()
};
TORCH_MODULE(ResidualBlock);

}  // namespace

void heatmap_keypoints(const torch::Tensor& joint_heatmaps, int64_t image_size, int64_t window,
                       torch::Tensor& uv, torch::Tensor& confidence) {
  torch::NoGradGuard no_grad;  // stage 1 is frozen wherever keypoints are read
  const torch::Tensor maps = joint_heatmaps.to(torch::kFloat).contiguous();
  const int64_t b = maps.size(0), c = maps.size(1), h = maps.size(2), w = maps.size(3);
  auto [peak, index] = maps.flatten(2).max(2);  // (B, C)
  const torch::Tensor peak_x = index.remainder(w).to(torch::kFloat);
  const torch::Tensor peak_y = index.div(w, "floor").to(torch::kFloat);
  torch::Tensor x = peak_x, y = peak_y;
  if (window > 0) {
    const auto opts = maps.options();
    const torch::Tensor xs = torch::arange(w, opts).view({1, 1, 1, w});
    const torch::Tensor ys = torch::arange(h, opts).view({1, 1, h, 1});
    const torch::Tensor in_window =
        ((xs - peak_x.view({b, c, 1, 1})).abs() <= static_cast<double>(window)) &
        ((ys - peak_y.view({b, c, 1, 1})).abs() <= static_cast<double>(window));
    const torch::Tensor weight = maps.clamp_min(0.0) * in_window.to(torch::kFloat);
    const torch::Tensor total = weight.sum({2, 3});
    // A map without positive values around its maximum keeps the maximum's pixel.
    const torch::Tensor usable = total > 1e-12;
    const torch::Tensor safe_total = total.clamp_min(1e-12);
    x = torch::where(usable, (weight * xs).sum({2, 3}) / safe_total, peak_x);
    y = torch::where(usable, (weight * ys).sum({2, 3}) / safe_total, peak_y);
  }
  // Heatmap pixel centres in input pixels: cell i spans input pixels [s·i, s·(i+1)).
  const double scale = static_cast<double>(image_size) / static_cast<double>(w);
  uv = torch::stack({scale * (x + 0.5) - 0.5, scale * (y + 0.5) - 0.5}, 2).view({b, 2, c / 2, 2});
  confidence = peak.view({b, 2, c / 2});
}

torch::Tensor triangulate_midpoint(const torch::Tensor& left_rays, const torch::Tensor& right_rays,
                                   const torch::Tensor& right_origin, double min_depth,
                                   double max_depth) {
  // Closest points s·l and o + t·r of the two rays (unit l, r): the normal equations give
  // s = (l·o − b·(r·o)) / (1 − b²), t = (b·(l·o) − r·o) / (1 − b²) with b = l·r.
  const torch::Tensor o = right_origin.to(left_rays.dtype());
  const torch::Tensor b = (left_rays * right_rays).sum(-1, true);
  const torch::Tensor lo = (left_rays * o).sum(-1, true);
  const torch::Tensor ro = (right_rays * o).sum(-1, true);
  const torch::Tensor raw_den = 1.0 - b * b;
  const torch::Tensor parallel = raw_den < 1e-7;  // a point at infinity: take the far limit
  const torch::Tensor den = raw_den.clamp_min(1e-7);
  const torch::Tensor s =
      torch::where(parallel, torch::full_like(b, max_depth), (lo - b * ro) / den)
          .clamp(min_depth, max_depth);
  const torch::Tensor t =
      torch::where(parallel, torch::full_like(b, max_depth), (b * lo - ro) / den)
          .clamp(min_depth, max_depth);
  return 0.5 * (s * left_rays + o + t * right_rays);
}

GeometricLifterImpl::GeometricLifterImpl(const LifterConfig& cfg, int64_t heatmaps, int64_t joints,
                                         int64_t size)
    : config(cfg), num_heatmaps(heatmaps), num_joints(joints), image_size(size) {
  const int64_t g = config.ray_grid;
  // Until set_geometry: every ray along the optical axis (a model without geometry is useless
  // but well defined).
  ray_table = register_buffer("ray_table",
                              torch::tensor({0.0F, 0.0F, 1.0F}).repeat({2, g * g, 1}).contiguous());
  right_origin = register_buffer("right_origin", torch::zeros({3}));
  pose_mean = register_buffer("pose_mean", torch::zeros({3 * joints}));
  pose_std = register_buffer("pose_std", torch::ones({3 * joints}));
  const int64_t in = lifter_features_per_joint() * heatmaps * window() + context_features();
  for (int k = 0; k < std::max(1, config.members); ++k) {
    members.emplace_back(in, config, 3 * joints);
    if (k > 0) {
      register_module("member" + std::to_string(k), members.back());
      continue;
    }
    const LifterMlp& first = members.front();
    register_module("input", first->input);
    register_module("input_bn", first->input_bn);
    register_module("blocks", first->blocks);
    register_module("output", first->output);
  }
}

LifterMlpImpl::LifterMlpImpl(int64_t in_features, const LifterConfig& config, int64_t outputs)
    : dropout(config.dropout),
      input(register_module("input", torch::nn::Linear(in_features, config.hidden))),
      input_bn(register_module("input_bn", torch::nn::BatchNorm1d(config.hidden))),
      blocks(register_module("blocks", torch::nn::ModuleList())) {
  for (int i = 0; i < config.blocks; ++i)
    blocks->push_back(ResidualBlock(config.hidden, config.dropout));
  // Made after the blocks, as before ensembles existed: a seed gives the same initial weights.
  output = register_module("output", torch::nn::Linear(config.hidden, outputs));
  // Start at the mean pose: the standardised output is 0 until the weights learn otherwise.
  torch::NoGradGuard no_grad;
  output->weight.zero_();
  output->bias.zero_();
}

torch::Tensor LifterMlpImpl::forward(const torch::Tensor& features, bool training) {
  torch::Tensor h = folded_input.defined() && !training ? folded_input(features).relu_()
                                                        : torch::relu(input_bn(input(features)));
  if (dropout > 0.0 && training) h = torch::dropout(h, dropout, true);
  for (const auto& block : *blocks)
    h = block->as<ResidualBlock>()->forward(h);
  return output(h);
}

void LifterMlpImpl::fold_batchnorm() {
  folded_input = fold(input, input_bn);
  for (const auto& block : *blocks) {
    auto* b = block->as<ResidualBlock>();
    b->folded1 = fold(b->fc1, b->bn1);
    b->folded2 = fold(b->fc2, b->bn2);
  }
}

torch::Tensor GeometricLifterImpl::rays(const torch::Tensor& uv) const {
  const int64_t g = config.ray_grid;
  const auto last = static_cast<double>(g - 1);
  const double scale = last / static_cast<double>(image_size);
  const torch::Tensor x = ((uv.select(-1, 0) + 0.5) * scale).clamp(0.0, last);
  const torch::Tensor y = ((uv.select(-1, 1) + 0.5) * scale).clamp(0.0, last);
  const torch::Tensor x0 = x.floor().clamp(0.0, last - 1.0);
  const torch::Tensor y0 = y.floor().clamp(0.0, last - 1.0);
  const torch::Tensor ax = (x - x0).unsqueeze(-1);
  const torch::Tensor ay = (y - y0).unsqueeze(-1);
  const torch::Tensor i00 = (y0 * g + x0).to(torch::kLong);  // (B, 2, NH)
  std::vector<torch::Tensor> per_view;
  for (int64_t view = 0; view < 2; ++view) {
    const torch::Tensor table = ray_table.select(0, view);  // (G·G, 3)
    const torch::Tensor i = i00.select(1, view);            // (B, NH)
    auto corner = [&](int64_t du, int64_t dv) {
      return table.index_select(0, (i + dv * g + du).flatten()).view({i.size(0), i.size(1), 3});
    };
    const torch::Tensor a = ax.select(1, view), c = ay.select(1, view);
    per_view.push_back((1 - c) * ((1 - a) * corner(0, 0) + a * corner(1, 0)) +
                       c * ((1 - a) * corner(0, 1) + a * corner(1, 1)));
  }
  torch::Tensor r = torch::stack(per_view, 1);  // (B, 2, NH, 3)
  return r / r.norm(2, -1, true).clamp_min(1e-9);
}

torch::Tensor GeometricLifterImpl::upright_from_camera(const torch::Tensor& context,
                                                       int64_t batch) const {
  const torch::Tensor identity =
      torch::eye(3, ray_table.options()).unsqueeze(0).expand({batch, 3, 3});
  if (!config.gravity_frame || !context.defined()) return identity;
  const torch::Tensor down = context.narrow(1, 0, 3).to(ray_table.dtype());  // (B, 3)
  const torch::Tensor known = context.select(1, 3) > 0.5;
  // Level forward: the camera's view plus its image-up, made level. Their sum lies along down
  // only for down = (z − y)/√2, a camera looking up: never for a downward rig.
  const torch::Tensor view_and_up =
      torch::tensor({0.0F, -1.0F, 1.0F}, down.options()).expand_as(down);
  torch::Tensor forward = view_and_up - (view_and_up * down).sum(-1, true) * down;
  forward = forward / forward.norm(2, -1, true).clamp_min(1e-6);
  const torch::Tensor right = torch::cross(down, forward, -1);  // x = y × z, as OpenCV's axes
  // Rows: the upright frame's axes in camera coordinates (x right, y down, z level forward).
  const torch::Tensor rotation = torch::stack({right, down, forward}, 1);  // (B, 3, 3)
  return torch::where(known.view({batch, 1, 1}), rotation, identity);
}

torch::Tensor GeometricLifterImpl::features(const torch::Tensor& uv,
                                            const torch::Tensor& confidence,
                                            const torch::Tensor& context) const {
  torch::Tensor upright;
  if (config.gravity_frame && context.defined()) upright = upright_from_camera(context, uv.size(0));
  torch::Tensor keypoints;
  if (uv.dim() == 5) {  // windows (B, T, 2, NH, 2): each frame's features, current frame first
    const int64_t b = uv.size(0), t = uv.size(1);
    if (t != window()) {
      throw std::invalid_argument("lifter: windows of " + std::to_string(t) +
                                  " frames, the model reads " + std::to_string(window()));
    }
    // Every frame of a window in the current frame's upright frame.
    const torch::Tensor per_frame =
        upright.defined() ? upright.unsqueeze(1).expand({b, t, 3, 3}).flatten(0, 1) : upright;
    keypoints = frame_features(uv.flatten(0, 1), confidence.flatten(0, 1), per_frame).view({b, -1});
  } else {
    const torch::Tensor one = frame_features(uv, confidence, upright);
    // A single frame for a temporal lifter: a still history, as where a stream starts.
    keypoints = window() == 1 ? one : one.repeat({1, window()});
  }
  const int64_t c = context_features();
  if (c == 0) return keypoints;
  if (!context.defined()) {  // nothing known: every value and flag 0
    return torch::cat({keypoints, torch::zeros({keypoints.size(0), c}, keypoints.options())}, 1);
  }
  if (context.dim() != 2 || context.size(0) != keypoints.size(0) || context.size(1) != c) {
    throw std::invalid_argument("lifter: a context of shape " + c10::str(context.sizes()) +
                                ", the model reads (" + std::to_string(keypoints.size(0)) + ", " +
                                std::to_string(c) + ")");
  }
  return torch::cat({keypoints, context.to(keypoints.options())}, 1);
}

torch::Tensor GeometricLifterImpl::frame_features(const torch::Tensor& uv,
                                                  const torch::Tensor& confidence,
                                                  const torch::Tensor& upright) const {
  const torch::Tensor r = rays(uv);
  torch::Tensor left = r.select(1, 0), right = r.select(1, 1);  // (B, NH, 3)
  torch::Tensor point = triangulate_midpoint(left, right, right_origin);
  if (upright.defined()) {  // v' = R v for each row: v · Rᵀ
    const torch::Tensor rt = upright.transpose(1, 2);
    left = torch::matmul(left, rt);
    right = torch::matmul(right, rt);
    point = torch::matmul(point, rt);
  }
  const torch::Tensor conf = confidence.clamp(0.0, 1.5).permute({0, 2, 1});  // (B, NH, 2)
  return torch::cat({left, right, conf, point}, -1).flatten(1);
}

torch::Tensor GeometricLifterImpl::forward_standardised(const torch::Tensor& uv,
                                                        const torch::Tensor& confidence,
                                                        const torch::Tensor& context) {
  const std::vector<torch::Tensor> each = forward_members_standardised(uv, confidence, context);
  return each.size() == 1 ? each.front() : torch::stack(each).mean(0);
}

std::vector<torch::Tensor> GeometricLifterImpl::forward_members_standardised(
    const torch::Tensor& uv, const torch::Tensor& confidence, const torch::Tensor& context) {
  const torch::Tensor x = features(uv, confidence, context);
  std::vector<torch::Tensor> out;
  for (LifterMlp& member : members)
    out.push_back(member->forward(x, is_training()));
  return out;
}

void GeometricLifterImpl::fold_batchnorm() {
  for (LifterMlp& member : members)
    member->fold_batchnorm();
}

torch::Tensor GeometricLifterImpl::pose_m(const torch::Tensor& standardised,
                                          const torch::Tensor& context) const {
  const torch::Tensor pose =
      (standardised * pose_std + pose_mean).view({standardised.size(0), num_joints, 3});
  if (!config.gravity_frame || !context.defined()) return pose;
  // Back from the upright frame: v = Rᵀ v' for each joint, v' · R.
  return torch::matmul(pose, upright_from_camera(context, standardised.size(0)));
}

torch::Tensor GeometricLifterImpl::forward(const torch::Tensor& uv, const torch::Tensor& confidence,
                                           const torch::Tensor& context) {
  return pose_m(forward_standardised(uv, confidence, context), context);
}

void GeometricLifterImpl::set_geometry(const LifterGeometry& geometry) {
  const int64_t g = config.ray_grid;
  if (geometry.grid != g || geometry.image_size != image_size) {
    throw std::invalid_argument("lifter geometry: a " + std::to_string(geometry.grid) +
                                "-sample table for " + std::to_string(geometry.image_size) +
                                " px images, the model expects " + std::to_string(g) + " for " +
                                std::to_string(image_size) + " px");
  }
  torch::NoGradGuard no_grad;
  for (int64_t view = 0; view < 2; ++view) {
    const auto& rays = geometry.rays[static_cast<size_t>(view)];
    ray_table.select(0, view).copy_(
        torch::from_blob(const_cast<float*>(rays.data()), {g * g, 3}, torch::kFloat));
  }
  right_origin.copy_(torch::tensor(
      {geometry.right_origin_m.x(), geometry.right_origin_m.y(), geometry.right_origin_m.z()}));
}

LifterGeometry GeometricLifterImpl::geometry() const {
  LifterGeometry g;
  g.image_size = static_cast<int>(image_size);
  g.grid = config.ray_grid;
  const torch::Tensor table = ray_table.to(torch::kCPU).contiguous();
  for (int64_t view = 0; view < 2; ++view) {
    const torch::Tensor t = table.select(0, view).contiguous();
    g.rays[static_cast<size_t>(view)].assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  }
  const torch::Tensor o = right_origin.to(torch::kCPU);
  g.right_origin_m = {o[0].item<float>(), o[1].item<float>(), o[2].item<float>()};
  return g;
}

void GeometricLifterImpl::set_pose_statistics(const std::vector<float>& mean,
                                              const std::vector<float>& std) {
  const auto n = static_cast<size_t>(3 * num_joints);
  if (mean.size() != n || std.size() != n) {
    throw std::invalid_argument("lifter: pose statistics need " + std::to_string(n) + " values");
  }
  torch::NoGradGuard no_grad;
  pose_mean.copy_(torch::tensor(mean));
  // A coordinate that never varies would divide by zero in the loss's standardised view.
  pose_std.copy_(torch::tensor(std).clamp_min(1e-3F));
}

}  // namespace ego3dpose::model
