#include <array>
#include <cmath>
#include <random>
#include <stdexcept>

#include <Eigen/Core>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/targets.hpp>
#include <ego3dpose/model/blob_samples.hpp>

namespace ego3dpose::model {

namespace {

constexpr double kPi = 3.14159265358979323846;

// A standing body seen from a head-mounted, downward-looking camera (reference §11's synthetic
// skeleton, left-camera OpenCV frame, metres).
const std::array<Eigen::Vector3d, 16>& base_pose() {
  static const std::array<Eigen::Vector3d, 16> pose = {Eigen::Vector3d(0.00, -0.08, 0.05),
                                                       {0.00, 0.05, 0.10},
                                                       {-0.18, 0.12, 0.15},
                                                       {0.18, 0.12, 0.15},
                                                       {-0.28, 0.35, 0.20},
                                                       {0.28, 0.35, 0.20},
                                                       {-0.30, 0.55, 0.35},
                                                       {0.26, 0.52, 0.12},
                                                       {-0.12, 0.60, 0.40},
                                                       {0.12, 0.60, 0.40},
                                                       {-0.14, 1.00, 0.55},
                                                       {0.14, 1.00, 0.50},
                                                       {-0.15, 1.40, 0.70},
                                                       {0.15, 1.38, 0.65},
                                                       {-0.15, 1.45, 0.85},
                                                       {0.15, 1.43, 0.80}};
  return pose;
}

// Equidistant fisheye, 180° across the image: r = f·θ with f = S/π.
Eigen::Vector2d project(const Eigen::Vector3d& p, int size) {
  const double f = size / kPi;
  const double c = (size - 1) / 2.0;
  const double rxy = std::hypot(p.x(), p.y());
  const double theta = std::atan2(rxy, p.z());
  if (rxy < 1e-12) return {c, c};
  return {c + f * theta * p.x() / rxy, c + f * theta * p.y() / rxy};
}

// Distinct colours so each joint is identifiable (RGB in [0, 1]).
Eigen::Vector3d joint_colour(int j) {
  const double h = std::fmod(j * 0.618033988749895, 1.0);
  const double s = j % 2 == 0 ? 1.0 : 0.6;
  const double v = 0.6 + 0.4 * ((j / 2) % 2);
  const double k = h * 6.0;
  const int i = static_cast<int>(k) % 6;
  const double fr = k - std::floor(k);
  const double p = v * (1 - s), q = v * (1 - fr * s), t = v * (1 - (1 - fr) * s);
  switch (i) {
    case 0:
      return {v, t, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, t};
    case 3:
      return {p, q, v};
    case 4:
      return {t, p, v};
    default:
      return {v, p, q};
  }
}

std::vector<float> draw(const std::vector<Eigen::Vector2d>& pts2d, int size, double sigma) {
  const auto s = static_cast<size_t>(size);
  std::array<std::vector<double>, 3> rgb;
  for (auto& plane : rgb)
    plane.assign(s * s, 0.0);
  const int radius = static_cast<int>(std::ceil(3 * sigma));
  for (size_t j = 0; j < pts2d.size(); ++j) {
    const Eigen::Vector3d colour = joint_colour(static_cast<int>(j));
    const int cx = static_cast<int>(std::lround(pts2d[j].x()));
    const int cy = static_cast<int>(std::lround(pts2d[j].y()));
    for (int y = std::max(0, cy - radius); y <= std::min(size - 1, cy + radius); ++y) {
      for (int x = std::max(0, cx - radius); x <= std::min(size - 1, cx + radius); ++x) {
        const double dx = x - pts2d[j].x();
        const double dy = y - pts2d[j].y();
        const double w = std::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma));
        const size_t i = static_cast<size_t>(y) * s + static_cast<size_t>(x);
        for (int c = 0; c < 3; ++c)
          rgb[c][i] = std::max(rgb[c][i], w * colour[c]);
      }
    }
  }
  // ImageNet-normalised RGB planes, as preprocessing writes them.
  const double mean[3] = {0.485, 0.456, 0.406};
  const double stdev[3] = {0.229, 0.224, 0.225};
  std::vector<float> out(3 * s * s);
  for (size_t c = 0; c < 3; ++c) {
    for (size_t i = 0; i < s * s; ++i) {
      out[c * s * s + i] = static_cast<float>((rgb[c][i] - mean[c]) / stdev[c]);
    }
  }
  return out;
}

}  // namespace

BlobSampleSource::BlobSampleSource(const BlobSamplesConfig& config) : config_(config) {
  if (config_.image_size < 32) throw std::invalid_argument("BlobSampleSource: image_size < 32");
  if (config_.blob_sigma_px <= 0.0) config_.blob_sigma_px = config_.image_size / 64.0;
}

StereoSample BlobSampleSource::load(size_t index) const {
  if (index >= config_.count) throw std::out_of_range("BlobSampleSource: index out of range");
  const Skeleton& sk = unrealego_skeleton();
  std::mt19937_64 rng(config_.seed * 0x9E3779B97F4A7C15ULL + index);
  std::uniform_real_distribution<double> jitter(-config_.joint_jitter_m, config_.joint_jitter_m);
  std::vector<Eigen::Vector3d> left(16);
  for (size_t j = 0; j < 16; ++j) {
    left[j] = base_pose()[j] + Eigen::Vector3d(jitter(rng), jitter(rng), 0.5 * jitter(rng));
  }
  const Eigen::Vector3d pelvis = 0.5 * (left[8] + left[9]) + Eigen::Vector3d(0, 0.05, 0);
  std::array<std::vector<Eigen::Vector3d>, 2> pts3d;
  std::array<std::vector<Eigen::Vector2d>, 2> pts2d;
  for (int v = 0; v < 2; ++v) {
    const Eigen::Vector3d offset(v == 0 ? 0.0 : config_.baseline_m, 0.0, 0.0);
    for (const auto& p : left) {
      pts3d[v].push_back(p - offset);
      pts2d[v].push_back(project(p - offset, config_.image_size));
    }
  }
  StereoSample sample;
  sample.image_size = config_.image_size;
  targets::TargetOptions options;
  options.image_size = config_.image_size;
  options.heatmap_size = config_.image_size / 4;
  options.pe_representation = config_.pe_representation;
  options.subpixel_joints = config_.subpixel_joint_targets;
  sample.targets = targets::make_stereo_targets(sk, pts2d, pts3d, options);
  std::vector<Eigen::Vector3d> local;
  for (const auto& p : left)
    local.push_back(p - pelvis);
  for (const auto& p : local) {
    for (int k = 0; k < 3; ++k)
      sample.pose_local_m.push_back(static_cast<float>(p[k]));
  }
  sample.limb_directions = targets::limb_orientations(sk, local);
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    sample.images[i] = draw(pts2d[i], config_.image_size, config_.blob_sigma_px);
    for (const Eigen::Vector2d& p : pts2d[i]) {
      sample.joints_2d_px[i].push_back(static_cast<float>(p.x()));
      sample.joints_2d_px[i].push_back(static_cast<float>(p.y()));
      const bool inside = p.x() >= -0.5 && p.y() >= -0.5 && p.x() < config_.image_size - 0.5 &&
                          p.y() < config_.image_size - 0.5;
      sample.joint_states[i].push_back(inside ? 2 : 0);  // blobs hide nothing
    }
  }
  sample.category = "blobs";
  sample.id = "blob-" + std::to_string(index);
  return sample;
}

}  // namespace ego3dpose::model
