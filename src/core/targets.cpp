#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include <ego3dpose/core/enum_names.hpp>
#include <ego3dpose/core/targets.hpp>

namespace ego3dpose::targets {
namespace {

constexpr int kKernelRadius = 4;  // scipy's truncate = 4.0 at σ = 1
constexpr int kKernelTaps = 2 * kKernelRadius + 1;
// Segments reaching farther than this many map sizes from the origin are clipped before they are
// rasterised, so a wild 2D joint cannot make the line walk take billions of steps. Real data
// (fisheye projections of a body around the head) stays far inside it, where lines are exact.
constexpr double kFarMapSizes = 64.0;

// The normalised discrete Gaussian, σ = 1, taps −4..4 (scipy.ndimage.gaussian_filter weights).
const std::array<double, kKernelTaps>& gaussian_kernel() {
  static const std::array<double, kKernelTaps> kernel = [] {
    std::array<double, kKernelTaps> w{};
    double sum = 0.0;
    for (int i = -kKernelRadius; i <= kKernelRadius; ++i) {
      const double v = std::exp(-0.5 * static_cast<double>(i * i));
      w[static_cast<size_t>(i + kKernelRadius)] = v;
      sum += v;
    }
    for (double& v : w)
      v /= sum;
    return w;
  }();
  return kernel;
}

double kernel_at(int offset) {
  return gaussian_kernel()[static_cast<size_t>(offset + kKernelRadius)];
}

// scipy's "reflect" (half-sample symmetric: d c b a | a b c d | d c b a) for any n ≥ 1.
int reflect_index(int i, int n) {
  const int period = 2 * n;
  int m = i % period;
  if (m < 0) m += period;
  return m < n ? m : period - 1 - m;
}

void check_options(const TargetOptions& options) {
  if (options.heatmap_size <= 0) {
    throw std::invalid_argument("targets: heatmap_size must be positive, got " +
                                std::to_string(options.heatmap_size));
  }
  if (options.image_size <= 0) {
    throw std::invalid_argument("targets: image_size must be positive, got " +
                                std::to_string(options.image_size));
  }
  if (!std::isfinite(options.pe_amplitude)) {
    throw std::invalid_argument("targets: pe_amplitude must be finite");
  }
}

template <typename Points>
void check_count(const Skeleton& skeleton, const Points& points, const char* what) {
  if (static_cast<int>(points.size()) != skeleton.num_joints()) {
    throw std::invalid_argument(std::string("targets: ") + what + " has " +
                                std::to_string(points.size()) + " joints but skeleton '" +
                                skeleton.name() + "' has " + std::to_string(skeleton.num_joints()));
  }
}

void check_finite_3d(const std::vector<Eigen::Vector3d>& pts3d, const char* what) {
  for (size_t j = 0; j < pts3d.size(); ++j) {
    if (!pts3d[j].allFinite()) {
      throw std::invalid_argument(std::string("targets: ") + what + " joint " + std::to_string(j) +
                                  " is not finite");
    }
  }
}

// exp(−d²/2) at every cell of a size×size map within kKernelRadius cells of `centre` (in cell
// units), d the distance to it: the continuous counterpart of the quantised joint map.
void subpixel_gaussian(float* map, int size, const Eigen::Vector2d& centre) {
  const double radius = static_cast<double>(kKernelRadius);
  const int r0 = std::max(0, static_cast<int>(std::ceil(centre.y() - radius)));
  const int r1 = std::min(size - 1, static_cast<int>(std::floor(centre.y() + radius)));
  const int c0 = std::max(0, static_cast<int>(std::ceil(centre.x() - radius)));
  const int c1 = std::min(size - 1, static_cast<int>(std::floor(centre.x() + radius)));
  for (int r = r0; r <= r1; ++r) {
    const double dy = static_cast<double>(r) - centre.y();
    for (int c = c0; c <= c1; ++c) {
      const double dx = static_cast<double>(c) - centre.x();
      map[static_cast<size_t>(r) * static_cast<size_t>(size) + static_cast<size_t>(c)] =
          static_cast<float>(std::exp(-0.5 * (dx * dx + dy * dy)));
    }
  }
}

double stride_of(const TargetOptions& options) {
  return static_cast<double>(options.image_size) / static_cast<double>(options.heatmap_size);
}

// Liang–Barsky clip of the segment a→b to the square [−limit, limit]²; false when nothing is left.
bool clip_segment(Eigen::Vector2d& a, Eigen::Vector2d& b, double limit) {
  const Eigen::Vector2d d = b - a;
  double t0 = 0.0;
  double t1 = 1.0;
  const std::array<double, 4> p{-d.x(), d.x(), -d.y(), d.y()};
  const std::array<double, 4> q{a.x() + limit, limit - a.x(), a.y() + limit, limit - a.y()};
  for (size_t i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0.0) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  const Eigen::Vector2d a0 = a;
  a = a0 + t0 * d;
  b = a0 + t1 * d;
  return true;
}

// Rows [r0, r1) × columns [c0, c1) of a map.
struct Box {
  int r0 = 0;
  int r1 = 0;
  int c0 = 0;
  int c1 = 0;
};

// σ = 1 blur in place of an H×W map whose non-zero values all lie inside `nonzero`. With zero
// borders only `nonzero` grown by the kernel radius can change, so a limb's line is blurred in
// its own neighbourhood instead of over the whole map (the result is the same). Reflect borders
// need `nonzero` to be the whole map.
void blur_in_place(float* data, int height, int width, BorderMode border, const Box& nonzero) {
  const Box out{
      std::max(0, nonzero.r0 - kKernelRadius), std::min(height, nonzero.r1 + kKernelRadius),
      std::max(0, nonzero.c0 - kKernelRadius), std::min(width, nonzero.c1 + kKernelRadius)};
  // Taps that fall outside the map: dropped for zero borders, mirrored for reflect.
  auto source = [border](int i, int n) -> int {
    if (i >= 0 && i < n) return i;
    return border == BorderMode::kReflect ? reflect_index(i, n) : -1;
  };
  const int cols = nonzero.c1 - nonzero.c0;
  const int rows = out.r1 - out.r0;
  if (cols <= 0 || rows <= 0) return;
  // Vertical pass over the non-zero columns (other columns stay zero through it).
  std::vector<double> vertical(static_cast<size_t>(rows) * static_cast<size_t>(cols), 0.0);
  for (int r = out.r0; r < out.r1; ++r) {
    double* acc = vertical.data() + static_cast<size_t>(r - out.r0) * static_cast<size_t>(cols);
    for (int k = -kKernelRadius; k <= kKernelRadius; ++k) {
      const int sr = source(r + k, height);
      if (sr < 0) continue;
      const double w = kernel_at(k);
      const float* in = data + static_cast<size_t>(sr) * static_cast<size_t>(width) +
                        static_cast<size_t>(nonzero.c0);
      for (int c = 0; c < cols; ++c) {
        acc[c] += w * static_cast<double>(in[c]);
      }
    }
  }
  // Horizontal pass, written straight back: the vertical buffer holds everything it reads.
  for (int r = out.r0; r < out.r1; ++r) {
    const double* in =
        vertical.data() + static_cast<size_t>(r - out.r0) * static_cast<size_t>(cols);
    float* row = data + static_cast<size_t>(r) * static_cast<size_t>(width);
    for (int c = out.c0; c < out.c1; ++c) {
      double acc = 0.0;
      for (int k = -kKernelRadius; k <= kKernelRadius; ++k) {
        const int sc = source(c + k, width) - nonzero.c0;
        if (sc >= 0 && sc < cols) acc += kernel_at(k) * in[sc];
      }
      row[c] = static_cast<float>(acc);
    }
  }
}

}  // namespace

std::vector<LinePixel> line_aa(int x0, int y0, int x1, int y1) {
  // Zingl's anti-aliased line as scikit-image's line_aa walks it: an integer error term, each
  // step emitting the pixel on the line and, where the line passes between pixels, one side pixel.
  const int dx = std::abs(x1 - x0);
  const int dy = std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1;
  const int sy = y0 < y1 ? 1 : -1;
  long long err = static_cast<long long>(dx) - dy;
  const double ed = (dx == 0 && dy == 0)
                        ? 1.0
                        : std::sqrt(static_cast<double>(dx) * static_cast<double>(dx) +
                                    static_cast<double>(dy) * static_cast<double>(dy));
  std::vector<LinePixel> out;
  out.reserve(static_cast<size_t>(2 * (std::max(dx, dy) + 1)));
  int x = x0;
  int y = y0;
  for (;;) {
    out.push_back({x, y, 1.0 - static_cast<double>(std::llabs(err - dx + dy)) / ed});
    const long long e2 = err;
    const int x_prev = x;
    if (2 * e2 >= -dx) {
      if (x == x1) break;
      if (static_cast<double>(e2 + dy) < ed) {
        out.push_back({x, y + sy, 1.0 - static_cast<double>(e2 + dy) / ed});
      }
      err -= dy;
      x += sx;
    }
    if (2 * e2 <= dy) {
      if (y == y1) break;
      if (static_cast<double>(dx - e2) < ed) {
        out.push_back({x_prev + sx, y, 1.0 - static_cast<double>(dx - e2) / ed});
      }
      err += dx;
      y += sy;
    }
  }
  return out;
}

void gaussian_blur_sigma1(std::vector<float>& map, int height, int width, BorderMode border,
                          size_t offset) {
  if (height <= 0 || width <= 0) {
    throw std::invalid_argument("gaussian_blur_sigma1: map size must be positive, got " +
                                std::to_string(height) + "x" + std::to_string(width));
  }
  const size_t count = static_cast<size_t>(height) * static_cast<size_t>(width);
  if (offset > map.size() || map.size() - offset < count) {
    throw std::invalid_argument("gaussian_blur_sigma1: buffer of " + std::to_string(map.size()) +
                                " values has no " + std::to_string(height) + "x" +
                                std::to_string(width) + " map at offset " + std::to_string(offset));
  }
  blur_in_place(map.data() + offset, height, width, border, Box{0, height, 0, width});
}

std::vector<float> joint_heatmaps(const Skeleton& skeleton,
                                  const std::vector<Eigen::Vector2d>& pts2d,
                                  const TargetOptions& options) {
  check_options(options);
  check_count(skeleton, pts2d, "pts2d");
  const int size = options.heatmap_size;
  const size_t plane = static_cast<size_t>(size) * static_cast<size_t>(size);
  const std::vector<int>& joints = skeleton.heatmap_joints();
  std::vector<float> maps(joints.size() * plane, 0.0f);
  const double stride = stride_of(options);
  // A single pixel blurred on a canvas padded by the kernel radius, cropped: that is exactly the
  // kernel's outer product clipped to the map (the padding keeps every tap off the canvas border,
  // so the border mode never matters), scaled so the centre tap is 1.
  const double peak = kernel_at(0) * kernel_at(0);
  for (size_t k = 0; k < joints.size(); ++k) {
    const Eigen::Vector2d q = pts2d[static_cast<size_t>(joints[k])] / stride;
    if (!q.allFinite()) continue;
    const double lo = -static_cast<double>(kKernelRadius);
    const double hi = static_cast<double>(size + kKernelRadius);
    if (q.x() < lo || q.x() >= hi || q.y() < lo || q.y() >= hi) continue;
    if (options.subpixel_joints) {
      const Eigen::Vector2d centre =
          (pts2d[static_cast<size_t>(joints[k])] + Eigen::Vector2d::Constant(0.5)) / stride -
          Eigen::Vector2d::Constant(0.5);
      subpixel_gaussian(maps.data() + k * plane, size, centre);
      continue;
    }
    const int col = static_cast<int>(std::floor(q.x()));
    const int row = static_cast<int>(std::floor(q.y()));
    float* map = maps.data() + k * plane;
    for (int r = std::max(0, row - kKernelRadius); r <= std::min(size - 1, row + kKernelRadius);
         ++r) {
      const double wr = kernel_at(r - row);
      for (int c = std::max(0, col - kKernelRadius); c <= std::min(size - 1, col + kKernelRadius);
           ++c) {
        map[static_cast<size_t>(r) * static_cast<size_t>(size) + static_cast<size_t>(c)] =
            static_cast<float>(wr * kernel_at(c - col) / peak);
      }
    }
  }
  return maps;
}

std::vector<float> limb_theta(const Skeleton& skeleton, const std::vector<Eigen::Vector3d>& pts3d) {
  check_count(skeleton, pts3d, "pts3d");
  check_finite_3d(pts3d, "pts3d");
  std::vector<float> theta;
  theta.reserve(skeleton.limbs().size());
  for (const Limb& limb : skeleton.limbs()) {
    const Eigen::Vector3d d =
        pts3d[static_cast<size_t>(limb.parent)] - pts3d[static_cast<size_t>(limb.child)];
    // atan2, not the reference's atan(Δz/‖Δxy‖): a limb along the optical axis gives ±π/2
    // instead of a division by zero (and 0, not NaN, for a zero-length limb).
    theta.push_back(static_cast<float>(std::atan2(d.z(), std::hypot(d.x(), d.y()))));
  }
  return theta;
}

namespace {
constexpr EnumName<PeRepresentation> kPeRepresentationNames[] = {
    {PeRepresentation::kTrig, "trig"},
    {PeRepresentation::kLine, "line"},
    {PeRepresentation::kAngle, "angle"},
    {PeRepresentation::kDepth, "depth"},
};
}  // namespace

int pe_maps_per_limb(PeRepresentation representation) {
  return representation == PeRepresentation::kTrig ? 2 : 1;
}

std::string to_string(PeRepresentation representation) {
  return enum_to_name(kPeRepresentationNames, representation);
}

PeRepresentation pe_representation_from_string(std::string_view name) {
  return enum_from_name(kPeRepresentationNames, name, "PE heatmap representation");
}

void limb_line_maps(const Skeleton& skeleton, const std::vector<Eigen::Vector2d>& pts2d,
                    const TargetOptions& options, std::vector<float>& pixel_lengths,
                    std::vector<float>& raw_maps,
                    const std::vector<std::array<double, 2>>* endpoint_weights) {
  check_options(options);
  check_count(skeleton, pts2d, "pts2d");
  if (endpoint_weights != nullptr && endpoint_weights->size() != skeleton.limbs().size()) {
    throw std::invalid_argument("limb_line_maps: " + std::to_string(endpoint_weights->size()) +
                                " endpoint weights for " + std::to_string(skeleton.limbs().size()) +
                                " limbs");
  }
  const int size = options.heatmap_size;
  const size_t plane = static_cast<size_t>(size) * static_cast<size_t>(size);
  const std::vector<Limb>& limbs = skeleton.limbs();
  pixel_lengths.assign(limbs.size(), 1.0f);
  raw_maps.assign(limbs.size() * plane, 0.0f);
  const double stride = stride_of(options);
  const double far = kFarMapSizes * static_cast<double>(size);
  for (size_t l = 0; l < limbs.size(); ++l) {
    Eigen::Vector2d a = pts2d[static_cast<size_t>(limbs[l].parent)] / stride;
    Eigen::Vector2d b = pts2d[static_cast<size_t>(limbs[l].child)] / stride;
    // A joint without a 2D position (non-finite) draws nothing; length 1 keeps the loss's 1/√ℓ
    // weight finite for the all-zero map.
    if (!a.allFinite() || !b.allFinite()) continue;
    // The length before rounding, +1 so it is never 0 (reference §4.4 step 2).
    pixel_lengths[l] = static_cast<float>((a - b).norm() + 1.0);
    if (a.cwiseAbs().maxCoeff() > far || b.cwiseAbs().maxCoeff() > far) {
      if (!clip_segment(a, b, far)) continue;
    }
    // numpy rint: round half to even (the default FE_TONEAREST mode), not std::round.
    const int x0 = static_cast<int>(std::nearbyint(a.x()));
    const int y0 = static_cast<int>(std::nearbyint(a.y()));
    const int x1 = static_cast<int>(std::nearbyint(b.x()));
    const int y1 = static_cast<int>(std::nearbyint(b.y()));
    float* map = raw_maps.data() + l * plane;
    // The weight at a pixel: linear between the endpoints, by the pixel's position projected on
    // the drawn segment (clamped to it).
    const std::array<double, 2>* weights =
        endpoint_weights != nullptr ? &(*endpoint_weights)[l] : nullptr;
    const double sx = x1 - x0;
    const double sy = y1 - y0;
    const double span = sx * sx + sy * sy;
    auto weight_at = [&](int x, int y) {
      if (weights == nullptr) return 1.0;
      const double t =
          span > 0.0 ? std::clamp(((x - x0) * sx + (y - y0) * sy) / span, 0.0, 1.0) : 0.5;
      return (1.0 - t) * (*weights)[0] + t * (*weights)[1];
    };
    Box drawn{size, 0, size, 0};
    for (const LinePixel& px : line_aa(x0, y0, x1, y1)) {
      // Pixels off the map are dropped one by one, so a partly visible limb is drawn partly.
      if (px.x < 0 || px.x >= size || px.y < 0 || px.y >= size) continue;
      map[static_cast<size_t>(px.y) * static_cast<size_t>(size) + static_cast<size_t>(px.x)] =
          static_cast<float>(px.value * weight_at(px.x, px.y));
      drawn = {std::min(drawn.r0, px.y), std::max(drawn.r1, px.y + 1), std::min(drawn.c0, px.x),
               std::max(drawn.c1, px.x + 1)};
    }
    if (drawn.r0 >= drawn.r1) continue;
    if (weights != nullptr) {
      blur_in_place(map, size, size, BorderMode::kReflect, Box{0, size, 0, size});
    } else {
      blur_in_place(map, size, size, BorderMode::kConstantZero, drawn);
    }
  }
}

ViewTargets make_view_targets(const Skeleton& skeleton, const std::vector<Eigen::Vector2d>& pts2d,
                              const std::vector<Eigen::Vector3d>& pts3d,
                              const TargetOptions& options, const std::vector<float>* theta) {
  ViewTargets out;
  out.joint_heatmaps = joint_heatmaps(skeleton, pts2d, options);
  const std::vector<Limb>& limbs = skeleton.limbs();
  const size_t num_limbs = limbs.size();
  std::vector<float> raw;
  if (options.pe_representation == PeRepresentation::kDepth) {
    check_count(skeleton, pts3d, "pts3d");
    // Camera-frame z in metres; a joint behind the image plane counts as depth 0 so the maps stay
    // non-negative (the paper offsets depth to keep it above zero).
    auto depth = [&](int joint) {
      const double z = pts3d[static_cast<size_t>(joint)].z();
      return std::isfinite(z) ? std::max(z, 0.0) : 0.0;
    };
    std::vector<std::array<double, 2>> weights;
    for (const Limb& limb : limbs)
      weights.push_back({depth(limb.parent), depth(limb.child)});
    limb_line_maps(skeleton, pts2d, options, out.pixel_lengths, raw, &weights);
    for (size_t l = 0; l < num_limbs; ++l) {
      // The reference's normaliser: length × mean depth, kept ≥ 1 like the plain length.
      const double mean_depth = 0.5 * (weights[l][0] + weights[l][1]);
      out.pixel_lengths[l] =
          static_cast<float>(std::max(1.0, static_cast<double>(out.pixel_lengths[l]) * mean_depth));
    }
  } else {
    limb_line_maps(skeleton, pts2d, options, out.pixel_lengths, raw);
  }
  if (theta != nullptr) {
    if (theta->size() != num_limbs) {
      throw std::invalid_argument("make_view_targets: theta override has " +
                                  std::to_string(theta->size()) + " values but skeleton '" +
                                  skeleton.name() + "' has " + std::to_string(num_limbs) +
                                  " limbs");
    }
    for (size_t l = 0; l < num_limbs; ++l) {
      if (!std::isfinite((*theta)[l])) {
        throw std::invalid_argument("make_view_targets: theta override of limb " +
                                    std::to_string(l) + " is not finite");
      }
    }
    out.limb_theta = *theta;
  } else {
    out.limb_theta = limb_theta(skeleton, pts3d);
  }
  const size_t plane =
      static_cast<size_t>(options.heatmap_size) * static_cast<size_t>(options.heatmap_size);
  const auto groups = static_cast<size_t>(pe_maps_per_limb(options.pe_representation));
  out.pe_maps.assign(groups * num_limbs * plane, 0.0f);
  for (size_t l = 0; l < num_limbs; ++l) {
    const double t = static_cast<double>(out.limb_theta[l]);
    // One scale per map of the limb: the map is scale × R.
    std::array<double, 2> scale{options.pe_amplitude, 0.0};
    switch (options.pe_representation) {
      case PeRepresentation::kTrig:
        scale = {options.pe_amplitude * std::cos(t), options.pe_amplitude * std::sin(t)};
        break;
      case PeRepresentation::kAngle:
        scale[0] = options.pe_amplitude * t;
        break;
      case PeRepresentation::kLine:
      case PeRepresentation::kDepth:  // the depth is already in R
        break;
    }
    const float* in = raw.data() + l * plane;
    for (size_t g = 0; g < groups; ++g) {
      float* map = out.pe_maps.data() + (g * num_limbs + l) * plane;
      for (size_t i = 0; i < plane; ++i)
        map[i] = static_cast<float>(scale[g] * static_cast<double>(in[i]));
    }
  }
  return out;
}

std::array<ViewTargets, 2> make_stereo_targets(
    const Skeleton& skeleton, const std::array<std::vector<Eigen::Vector2d>, 2>& pts2d,
    const std::array<std::vector<Eigen::Vector3d>, 2>& pts3d, const TargetOptions& options) {
  std::array<ViewTargets, 2> out;
  out[0] = make_view_targets(skeleton, pts2d[0], pts3d[0], options);
  switch (options.theta_source) {
    case ThetaSource::kPerView:
      out[1] = make_view_targets(skeleton, pts2d[1], pts3d[1], options);
      break;
    case ThetaSource::kLeftForBoth:
      out[1] = make_view_targets(skeleton, pts2d[1], pts3d[1], options, &out[0].limb_theta);
      break;
  }
  return out;
}

std::vector<float> limb_orientations(const Skeleton& skeleton,
                                     const std::vector<Eigen::Vector3d>& pose) {
  check_count(skeleton, pose, "pose");
  check_finite_3d(pose, "pose");
  std::vector<float> out;
  out.reserve(3 * skeleton.limbs().size());
  for (const Limb& limb : skeleton.limbs()) {
    const Eigen::Vector3d d =
        pose[static_cast<size_t>(limb.child)] - pose[static_cast<size_t>(limb.parent)];
    const double n = d.norm();
    // A zero-length limb has no direction; zero (not the reference's NaN) keeps the loss finite.
    const Eigen::Vector3d u = n > 0.0 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
    out.push_back(static_cast<float>(u.x()));
    out.push_back(static_cast<float>(u.y()));
    out.push_back(static_cast<float>(u.z()));
  }
  return out;
}

std::vector<std::vector<int>> body_part_chains(const Skeleton& skeleton) {
  // Reference §1.4: arms from the shoulder, legs from the hip, to the wrist and the ankle.
  std::vector<std::vector<std::string_view>> names;
  if (skeleton.name() == "unrealego") {
    names = {{"upperarm_l", "lowerarm_l", "hand_l"},
             {"upperarm_r", "lowerarm_r", "hand_r"},
             {"thigh_l", "calf_l", "foot_l"},
             {"thigh_r", "calf_r", "foot_r"}};
  } else if (skeleton.name() == "egocap") {
    names = {{"left_shoulder", "left_elbow", "left_wrist"},
             {"right_shoulder", "right_elbow", "right_wrist"},
             {"left_hip", "left_knee", "left_ankle"},
             {"right_hip", "right_knee", "right_ankle"}};
  } else {
    throw std::invalid_argument("targets: joint set '" + skeleton.name() +
                                "' has no body-part chains (known: unrealego, egocap)");
  }
  std::vector<std::vector<int>> chains;
  for (const auto& chain : names) {
    std::vector<int>& joints = chains.emplace_back();
    for (std::string_view name : chain)
      joints.push_back(skeleton.index_of(name));
  }
  return chains;
}

double body_part_thickness_px(int size) {
  return 30.0 * static_cast<double>(size) / 256.0;
}

std::vector<float> body_part_masks(const Skeleton& skeleton,
                                   const std::vector<Eigen::Vector2d>& pts2d, int size,
                                   double thickness_px) {
  check_count(skeleton, pts2d, "pts2d");
  if (size <= 0) throw std::invalid_argument("targets: mask size must be positive");
  const auto s = static_cast<size_t>(size);
  const std::vector<std::vector<int>> chains = body_part_chains(skeleton);
  std::vector<float> masks(chains.size() * s * s, 0.0F);
  const double radius = 0.5 * thickness_px;
  for (size_t c = 0; c < chains.size(); ++c) {
    float* mask = masks.data() + c * s * s;
    for (size_t k = 0; k + 1 < chains[c].size(); ++k) {
      const Eigen::Vector2d& pa = pts2d[static_cast<size_t>(chains[c][k])];
      const Eigen::Vector2d& pb = pts2d[static_cast<size_t>(chains[c][k + 1])];
      if (!pa.allFinite() || !pb.allFinite()) continue;
      const Eigen::Vector2d a(std::trunc(pa.x()), std::trunc(pa.y()));
      const Eigen::Vector2d b(std::trunc(pb.x()), std::trunc(pb.y()));
      const Eigen::Vector2d ab = b - a;
      const double length_sq = ab.squaredNorm();
      // Only the capsule's bounding box within the image is visited.
      const auto lo = [&](double v) {
        return static_cast<int>(std::clamp(std::floor(v - radius), 0.0, double(size)));
      };
      const auto hi = [&](double v) {
        return static_cast<int>(std::clamp(std::ceil(v + radius), -1.0, double(size - 1)));
      };
      const int x0 = lo(std::min(a.x(), b.x())), x1 = hi(std::max(a.x(), b.x()));
      const int y0 = lo(std::min(a.y(), b.y())), y1 = hi(std::max(a.y(), b.y()));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const Eigen::Vector2d p(x, y);
          const double t =
              length_sq > 0.0 ? std::clamp((p - a).dot(ab) / length_sq, 0.0, 1.0) : 0.0;
          if ((p - (a + t * ab)).squaredNorm() <= radius * radius) {
            mask[static_cast<size_t>(y) * s + static_cast<size_t>(x)] = 1.0F;
          }
        }
      }
    }
  }
  return masks;
}

}  // namespace ego3dpose::targets
