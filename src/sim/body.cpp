#include <algorithm>
#include <cmath>
#include <cstdio>

#include <ego3dpose/sim/body.hpp>

namespace ego3dpose::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Vector3f hsv_to_rgb(float h, float s, float v) {
  const float c = v * s;
  const float hp = std::fmod(h, 1.0f) * 6.0f;
  const float x = c * (1.0f - std::abs(std::fmod(hp, 2.0f) - 1.0f));
  Eigen::Vector3f rgb;
  if (hp < 1)
    rgb = {c, x, 0};
  else if (hp < 2)
    rgb = {x, c, 0};
  else if (hp < 3)
    rgb = {0, c, x};
  else if (hp < 4)
    rgb = {0, x, c};
  else if (hp < 5)
    rgb = {x, 0, c};
  else
    rgb = {c, 0, x};
  return rgb + Eigen::Vector3f::Constant(v - c);
}

Eigen::Vector3d unit_or(const Eigen::Vector3d& v, const Eigen::Vector3d& fallback) {
  const double n = v.norm();
  return n > 1e-9 ? Eigen::Vector3d(v / n) : fallback;
}

}  // namespace

Subject random_subject(uint64_t seed, int index, const SubjectOptions& options) {
  std::mt19937_64 rng(seed ^ (0xA24BAED4963EE407ULL * static_cast<uint64_t>(index + 1)));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  auto uf = [&](double lo, double hi) { return static_cast<float>(lo + (hi - lo) * u(rng)); };
  Subject s;
  char id[16];
  std::snprintf(id, sizeof id, "S%03d", index);
  s.id = id;
  s.height_m = options.min_height_m + (options.max_height_m - options.min_height_m) * u(rng);
  s.lengths = default_bone_lengths(s.height_m);
  for (int j = 1; j < kNumBodyJoints; ++j) {
    const int m = body_joint_mirror(j);
    if (m < j) continue;  // symmetric: set both sides from one draw
    const double f = std::clamp(1.0 + options.proportion_jitter * n(rng), 0.8, 1.2);
    s.lengths[static_cast<size_t>(j)] *= f;
    if (m != j) s.lengths[static_cast<size_t>(m)] = s.lengths[static_cast<size_t>(j)];
  }
  s.thickness = options.min_thickness + (options.max_thickness - options.min_thickness) * u(rng);
  s.long_sleeves = u(rng) < 0.6;
  s.shorts = u(rng) < 0.25;

  // Skin: between a light and a dark tone, with a little warmth variation.
  const float tone = uf(0.0, 1.0);
  const Eigen::Vector3f light(0.96f, 0.80f, 0.69f), dark(0.30f, 0.19f, 0.13f);
  MaterialLook& skin = s.looks[static_cast<size_t>(Material::kSkin)];
  skin.base_rgb = (light * (1.0f - tone) + dark * tone)
                      .cwiseProduct(Eigen::Vector3f(uf(0.95, 1.05), uf(0.95, 1.02), uf(0.92, 1.0)));
  skin.base_rgb = skin.base_rgb.cwiseMin(1.0f);
  skin.second_rgb = skin.base_rgb;
  for (Material m : {Material::kShirt, Material::kTrousers, Material::kShoes, Material::kHair}) {
    MaterialLook& look = s.looks[static_cast<size_t>(m)];
    const float hue = uf(0, 1);
    switch (m) {
      case Material::kShirt:
        look.base_rgb = hsv_to_rgb(hue, uf(0.1, 0.9), uf(0.25, 0.95));
        look.second_rgb =
            hsv_to_rgb(std::fmod(hue + uf(0.2, 0.8), 1.0f), uf(0.0, 0.8), uf(0.1, 1.0));
        break;
      case Material::kTrousers:
        look.base_rgb = hsv_to_rgb(hue, uf(0.0, 0.7), uf(0.1, 0.6));
        look.second_rgb = look.base_rgb * uf(0.6, 0.9);
        break;
      case Material::kShoes:
        look.base_rgb = u(rng) < 0.3 ? Eigen::Vector3f(0.9f, 0.9f, 0.88f)
                                     : hsv_to_rgb(hue, uf(0, 0.6), uf(0.05, 0.4));
        look.second_rgb = look.base_rgb;
        break;
      default:
        look.base_rgb = hsv_to_rgb(uf(0.05, 0.12), uf(0.3, 0.8), uf(0.05, 0.5));
        look.second_rgb = look.base_rgb;
        break;
    }
    const double p = u(rng);
    look.pattern = p < 0.5 ? Pattern::kSolid : p < 0.8 ? Pattern::kStripes : Pattern::kChecks;
    if (m == Material::kShoes || m == Material::kHair) look.pattern = Pattern::kSolid;
    look.pattern_period_m = uf(0.02, 0.08);
  }
  return s;
}

const std::vector<int>& capsule_joints() {
  static const std::vector<int> joints = {
      kHead,  kHead,  kNeck,  kNeck,  kSpine, kPelvis, kLowerarmL, kLowerarmR,
      kHandL, kHandR, kHandL, kHandR, kCalfL, kCalfR,  kFootL,     kFootR,
      kBallL, kBallR, kCalfL, kCalfR, kFootL, kFootR,  kLowerarmL, kLowerarmR};
  return joints;
}

std::vector<Capsule> body_capsules(const Subject& subject, const BodyPose& pose) {
  const auto& p = pose.p_world;
  const double k = subject.height_m / 1.75;
  const double t = k * subject.thickness;
  const Eigen::Matrix3d R_head = pose.R_world_head.toRotationMatrix();
  const Eigen::Vector3d fwd = R_head.col(0), up = R_head.col(2);
  const Material sleeve = subject.long_sleeves ? Material::kShirt : Material::kSkin;
  const Material shin_material = subject.shorts ? Material::kSkin : Material::kTrousers;
  std::vector<Capsule> c;
  c.reserve(24);
  // Head (skull), neck.
  c.push_back({p[kHead] + k * (0.04 * up + 0.02 * fwd), p[kHead] + k * (0.10 * up + 0.005 * fwd),
               0.095 * k, Material::kSkin});
  c.push_back({p[kNeck], p[kHead], 0.055 * t, Material::kSkin});
  // Chest, shoulder girdle, abdomen, hips.
  c.push_back({p[kSpine], p[kNeck] - k * 0.03 * unit_or(p[kNeck] - p[kSpine], up), 0.13 * t,
               Material::kShirt});
  c.push_back({p[kUpperarmL], p[kUpperarmR], 0.065 * t, Material::kShirt});
  c.push_back({p[kPelvis], p[kSpine], 0.125 * t, Material::kShirt});
  c.push_back({p[kThighL], p[kThighR], 0.105 * t, Material::kTrousers});
  for (int side = 0; side < 2; ++side) {
    const auto ua = static_cast<size_t>(side == 0 ? kUpperarmL : kUpperarmR);
    c.push_back({p[ua], p[ua + 2], 0.05 * t, Material::kShirt});
  }
  for (int side = 0; side < 2; ++side) {
    const auto la = static_cast<size_t>(side == 0 ? kLowerarmL : kLowerarmR);
    c.push_back({p[la], p[la + 2], 0.04 * t, sleeve});
  }
  for (int side = 0; side < 2; ++side) {
    const auto la = static_cast<size_t>(side == 0 ? kLowerarmL : kLowerarmR);
    const auto ha = la + 2;
    const Eigen::Vector3d d = unit_or(p[ha] - p[la], -up);
    c.push_back({p[ha] + 0.01 * k * d, p[ha] + 0.08 * k * d, 0.035 * t, Material::kSkin});
  }
  for (int side = 0; side < 2; ++side) {
    const auto th = static_cast<size_t>(side == 0 ? kThighL : kThighR);
    c.push_back({p[th], p[th + 2], 0.075 * t, Material::kTrousers});
  }
  for (int side = 0; side < 2; ++side) {
    const auto ca = static_cast<size_t>(side == 0 ? kCalfL : kCalfR);
    c.push_back({p[ca], p[ca + 2], 0.05 * t, shin_material});
  }
  for (int side = 0; side < 2; ++side) {
    const auto fo = static_cast<size_t>(side == 0 ? kFootL : kFootR);
    const auto ba = fo + 2;
    const Eigen::Vector3d d = unit_or(p[ba] - p[fo], fwd);
    c.push_back({p[fo] - 0.02 * k * d, p[ba] + 0.04 * k * d, 0.045 * k, Material::kShoes});
  }
  // Muscle bulk overlapping the proximal part of the long bones, so limbs taper.
  for (int side = 0; side < 2; ++side) {
    const auto th = static_cast<size_t>(side == 0 ? kThighL : kThighR);
    c.push_back({p[th], p[th] + 0.45 * (p[th + 2] - p[th]), 0.088 * t, Material::kTrousers});
  }
  for (int side = 0; side < 2; ++side) {
    const auto ca = static_cast<size_t>(side == 0 ? kCalfL : kCalfR);
    const Eigen::Vector3d shin = p[ca + 2] - p[ca];
    c.push_back({p[ca] + 0.15 * shin, p[ca] + 0.5 * shin, 0.062 * t, shin_material});
  }
  for (int side = 0; side < 2; ++side) {
    const auto ua = static_cast<size_t>(side == 0 ? kUpperarmL : kUpperarmR);
    c.push_back({p[ua], p[ua] + 0.45 * (p[ua + 2] - p[ua]), 0.057 * t, Material::kShirt});
  }
  return c;
}

Eigen::Isometry3d head_from_device(const HeadMount& mount, const Subject& subject, uint64_t seed) {
  std::mt19937_64 rng(seed * 0xD1B54A32D192ED03ULL + 0x9E37ULL);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3d nominal;
  // Device axes (x right, y down, z forward) in the head frame (x forward, y left, z up).
  nominal.col(0) = Eigen::Vector3d(0, -1, 0);
  nominal.col(1) = Eigen::Vector3d(0, 0, -1);
  nominal.col(2) = Eigen::Vector3d(1, 0, 0);
  // Pitching the device down turns its z toward its +y: a negative rotation about its x.
  const Eigen::Matrix3d pitch =
      Eigen::AngleAxisd(-mount.extra_pitch_deg * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d jitter_rot =
      mount.jitter_rotation_deg * kDeg * Eigen::Vector3d(u(rng), u(rng), u(rng));
  const Eigen::Vector3d jitter_t =
      mount.jitter_translation_m * Eigen::Vector3d(u(rng), u(rng), u(rng));
  Eigen::Matrix3d jitter = Eigen::Matrix3d::Identity();
  if (jitter_rot.norm() > 0)
    jitter = Eigen::AngleAxisd(jitter_rot.norm(), jitter_rot.normalized()).toRotationMatrix();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = nominal * pitch * jitter;
  T.translation() = mount.device_in_head * (subject.height_m / 1.75) + jitter_t;
  return T;
}

Eigen::Isometry3d world_from_head(const BodyPose& pose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = pose.R_world_head.toRotationMatrix();
  T.translation() = pose.p_world[kHead];
  return T;
}

}  // namespace ego3dpose::sim
