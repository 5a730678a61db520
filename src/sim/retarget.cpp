#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {
namespace {

constexpr std::array<const char*, kNumBodyJoints> kNames = {
    "pelvis",     "spine_03",   "neck_01", "head",   "upperarm_l", "upperarm_r",
    "lowerarm_l", "lowerarm_r", "hand_l",  "hand_r", "thigh_l",    "thigh_r",
    "calf_l",     "calf_r",     "foot_l",  "foot_r", "ball_l",     "ball_r"};
constexpr std::array<int, kNumBodyJoints> kParents = {
    -1,         kPelvis, kSpine,  kNeck,   kNeck,   kNeck,  kUpperarmL, kUpperarmR, kLowerarmL,
    kLowerarmR, kPelvis, kPelvis, kThighL, kThighR, kCalfL, kCalfR,     kFootL,     kFootR};
constexpr std::array<int, kNumBodyJoints> kMirror = {
    kPelvis, kSpine,  kNeck,   kHead,  kUpperarmR, kUpperarmL, kLowerarmR, kLowerarmL, kHandR,
    kHandL,  kThighR, kThighL, kCalfR, kCalfL,     kFootR,     kFootL,     kBallR,     kBallL};

Eigen::Vector3d safe_normalized(const Eigen::Vector3d& v, const Eigen::Vector3d& fallback) {
  const double n = v.norm();
  return n > 1e-9 ? Eigen::Vector3d(v / n) : fallback;
}

double leg_length(const BoneLengths& l) {
  return 0.5 * (l[kCalfL] + l[kCalfR] + l[kFootL] + l[kFootR]);
}

// Shifts a clip vertically so that, in its lower decile of frames, the body's lowest point
// touches the ground (ground_margin = 0).
void settle_on_ground(MotionClip& clip, double clearance) {
  if (clip.frames.empty()) return;
  std::vector<double> lows;
  lows.reserve(clip.frames.size());
  for (const auto& f : clip.frames)
    lows.push_back(ground_margin(f, clearance));
  const size_t k = lows.size() / 10;
  std::nth_element(lows.begin(), lows.begin() + static_cast<std::ptrdiff_t>(k), lows.end());
  const double shift = -lows[k];
  for (auto& f : clip.frames) {
    for (auto& p : f.p_world)
      p.z() += shift;
  }
}

// Unit bone directions of one pose; `fallback` supplies a direction for coincident joints.
std::array<Eigen::Vector3d, kNumBodyJoints> directions(
    const std::array<Eigen::Vector3d, kNumBodyJoints>& p,
    const std::array<Eigen::Vector3d, kNumBodyJoints>& fallback) {
  std::array<Eigen::Vector3d, kNumBodyJoints> d;
  d[kPelvis] = Eigen::Vector3d::Zero();
  for (int b = 1; b < kNumBodyJoints; ++b) {
    const auto i = static_cast<size_t>(b);
    d[i] = safe_normalized(p[i] - p[static_cast<size_t>(kParents[i])], fallback[i]);
  }
  return d;
}

void chain(const Eigen::Vector3d& pelvis, const std::array<Eigen::Vector3d, kNumBodyJoints>& dir,
           const BoneLengths& lengths, std::array<Eigen::Vector3d, kNumBodyJoints>& out) {
  out[kPelvis] = pelvis;
  for (int b = 1; b < kNumBodyJoints; ++b) {
    const auto i = static_cast<size_t>(b);
    out[i] = out[static_cast<size_t>(kParents[i])] + lengths[i] * dir[i];
  }
}

std::array<Eigen::Vector3d, kNumBodyJoints> rest_directions() {
  std::array<Eigen::Vector3d, kNumBodyJoints> d;
  const Eigen::Vector3d up(0, 0, 1), down(0, 0, -1), fwd(1, 0, 0);
  d[kPelvis] = Eigen::Vector3d::Zero();
  d[kSpine] = d[kNeck] = d[kHead] = up;
  d[kUpperarmL] = Eigen::Vector3d(0, 0.96, -0.28).normalized();
  d[kUpperarmR] = Eigen::Vector3d(0, -0.96, -0.28).normalized();
  d[kLowerarmL] = d[kLowerarmR] = d[kHandL] = d[kHandR] = down;
  d[kThighL] = Eigen::Vector3d(0, 0.87, -0.5).normalized();
  d[kThighR] = Eigen::Vector3d(0, -0.87, -0.5).normalized();
  d[kCalfL] = d[kCalfR] = d[kFootL] = d[kFootR] = down;
  d[kBallL] = d[kBallR] = Eigen::Vector3d(0.9, 0, -0.43).normalized();
  (void)fwd;
  return d;
}

}  // namespace

double ground_margin(const BodyPose& pose, double foot_clearance_m) {
  // How far each joint sits inside its body part (about the capsule radii of body.cpp): a body
  // lying on the floor rests on its torso, not on the joint centres.
  static constexpr std::array<double, kNumBodyJoints> kDepth = {0.11, 0.12, 0.06, 0.10, 0.06, 0.06,
                                                                0.05, 0.05, 0.04, 0.04, 0.08, 0.08,
                                                                0.06, 0.06, 0.06, 0.06, 0.0,  0.0};
  double margin = 1e9;
  for (size_t j = 0; j < kNumBodyJoints; ++j) {
    const bool ball = j == kBallL || j == kBallR;
    margin = std::min(margin, pose.p_world[j].z() - (ball ? foot_clearance_m : kDepth[j]));
  }
  return margin;
}

const char* body_joint_name(int joint) {
  return kNames.at(static_cast<size_t>(joint));
}
int body_joint_parent(int joint) {
  return kParents.at(static_cast<size_t>(joint));
}
int body_joint_mirror(int joint) {
  return kMirror.at(static_cast<size_t>(joint));
}

const std::array<int, 16>& unrealego_body_joints() {
  static const std::array<int, 16> joints = {
      kHead,   kNeck,   kUpperarmL, kUpperarmR, kLowerarmL, kLowerarmR, kHandL, kHandR,
      kThighL, kThighR, kCalfL,     kCalfR,     kFootL,     kFootR,     kBallL, kBallR};
  return joints;
}

BoneLengths default_bone_lengths(double height_m) {
  // Standing height = ankle height (0.07) + calf + thigh + hip drop (0.05) + spine + neck +
  // crown above the head joint (0.15): 0.07 + 0.40 + 0.41 + 0.05 + 0.27 + 0.30 + 0.10 + 0.15.
  BoneLengths l{};
  l[kPelvis] = 0.0;
  l[kSpine] = 0.27;
  l[kNeck] = 0.30;
  l[kHead] = 0.10;
  l[kUpperarmL] = l[kUpperarmR] = 0.19;
  l[kLowerarmL] = l[kLowerarmR] = 0.29;
  l[kHandL] = l[kHandR] = 0.26;
  l[kThighL] = l[kThighR] = 0.10;
  l[kCalfL] = l[kCalfR] = 0.41;
  l[kFootL] = l[kFootR] = 0.40;
  l[kBallL] = l[kBallR] = 0.14;
  for (auto& v : l)
    v *= height_m / 1.75;
  return l;
}

Eigen::Matrix3d JointMap::world_from_source() const {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  if (up_axis == 'y') {
    // A cyclic permutation (a proper rotation): world x = source z, y = source x, z = source y.
    m << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  }
  return m;
}

void JointMap::check_against(const SourceMotion& motion) const {
  for (int b = 0; b < kNumBodyJoints; ++b) {
    const auto& p = points[static_cast<size_t>(b)];
    if (motion.find_joint(p.joint) < 0) {
      throw MotionError(motion.source + ": joint map '" + name + "' (" + path + ") maps " +
                        kNames[static_cast<size_t>(b)] + " to '" + p.joint +
                        "', which the clip does not have");
    }
  }
  if (motion.find_joint(head_joint) < 0) {
    throw MotionError(motion.source + ": joint map '" + name + "' head_joint '" + head_joint +
                      "' is not in the clip");
  }
}

bool JointMap::matches(const SourceMotion& motion) const {
  if (detect.empty()) return false;
  for (const auto& j : detect) {
    if (motion.find_joint(j) < 0) return false;
  }
  return true;
}

JointMap load_joint_map(const std::string& path) {
  ConfigReader reader = ConfigReader::from_file(path);
  JointMap map;
  map.path = path;
  reader.require("name", map.name);
  reader.get("units_to_m", map.units_to_m);
  reader.check(map.units_to_m > 0.0, "units_to_m", "must be positive");
  std::string up = "y";
  reader.get("up_axis", up);
  reader.check(up == "y" || up == "z", "up_axis", "must be y or z");
  map.up_axis = up[0];
  reader.get("reference_frame", map.reference_frame);
  reader.check(map.reference_frame >= -1, "reference_frame", "must be a frame index or -1 (rest)");
  reader.require("head_joint", map.head_joint);
  reader.get("detect", map.detect);
  ConfigReader joints = reader.child("joints");
  for (int b = 0; b < kNumBodyJoints; ++b) {
    const std::string key = kNames[static_cast<size_t>(b)];
    auto& point = map.points[static_cast<size_t>(b)];
    if (!joints.has(key)) joints.fail(key, "is required but missing");
    const YAML::Node node = joints.node()[key];
    if (node.IsScalar()) {
      joints.require(key, point.joint);
    } else {
      ConfigReader entry = joints.child(key);
      entry.require("joint", point.joint);
      std::vector<double> offset;
      entry.get("offset", offset);
      entry.check(offset.empty() || offset.size() == 3, "offset", "must have 3 numbers");
      if (offset.size() == 3) point.offset = {offset[0], offset[1], offset[2]};
    }
  }
  reader.warn_unknown_keys();
  return map;
}

std::vector<JointMap> load_joint_maps(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("joint_map_", 0) == 0 && entry.path().extension() == ".yaml") {
      files.push_back(entry.path().string());
    }
  }
  if (ec) throw MotionError(folder + ": cannot list joint maps: " + ec.message());
  std::sort(files.begin(), files.end());
  std::vector<JointMap> maps;
  for (const auto& f : files)
    maps.push_back(load_joint_map(f));
  return maps;
}

std::string default_synth_config_dir() {
  if (const char* env = std::getenv("EGO3DPOSE_SYNTH_CONFIG_DIR")) return env;
  return EGO3DPOSE_SYNTH_CONFIG_DIR;
}

const JointMap& detect_joint_map(const SourceMotion& motion, const std::vector<JointMap>& maps) {
  for (const auto& m : maps) {
    if (m.matches(motion)) return m;
  }
  throw MotionError(motion.source + ": no joint map recognises this rig (root '" +
                    (motion.joints.empty() ? std::string() : motion.joints[0].name) +
                    "'); write a config/synth/joint_map_<rig>.yaml for it");
}

MotionClip retarget(const SourceMotion& motion, const JointMap& map,
                    const RetargetOptions& options) {
  map.check_against(motion);
  if (motion.num_frames() == 0) throw MotionError(motion.source + ": clip has no frames");
  const Eigen::Matrix3d Wr = map.world_from_source();
  std::array<int, kNumBodyJoints> index{};
  for (int b = 0; b < kNumBodyJoints; ++b) {
    index[static_cast<size_t>(b)] = motion.find_joint(map.points[static_cast<size_t>(b)].joint);
  }
  const auto head_index = static_cast<size_t>(motion.find_joint(map.head_joint));
  auto points_at = [&](const std::vector<Eigen::Isometry3d>& G) {
    std::array<Eigen::Vector3d, kNumBodyJoints> p;
    for (size_t b = 0; b < p.size(); ++b) {
      p[b] = map.units_to_m * (Wr * (G[static_cast<size_t>(index[b])] * map.points[b].offset));
    }
    return p;
  };

  std::vector<Eigen::Isometry3d> G_ref;
  if (map.reference_frame < 0) {
    SourceMotion rest;
    rest.joints = motion.joints;
    rest.rotations.assign(
        1, std::vector<Eigen::Quaterniond>(motion.joints.size(), Eigen::Quaterniond::Identity()));
    rest.translations.assign(
        1, std::vector<Eigen::Vector3d>(motion.joints.size(), Eigen::Vector3d::Zero()));
    G_ref = rest.global_transforms(0);
  } else {
    G_ref = motion.global_transforms(
        std::min(static_cast<size_t>(map.reference_frame), motion.num_frames() - 1));
  }
  const auto P_ref = points_at(G_ref);
  Eigen::Vector3d left = P_ref[kThighL] - P_ref[kThighR];
  left.z() = 0.0;
  left = safe_normalized(left, Eigen::Vector3d::UnitY());
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d F_ref;
  F_ref.col(0) = left.cross(up);
  F_ref.col(1) = left;
  F_ref.col(2) = up;
  const Eigen::Matrix3d R_ref_head = G_ref[head_index].linear();

  BoneLengths source_lengths{};
  for (int b = 1; b < kNumBodyJoints; ++b) {
    const auto i = static_cast<size_t>(b);
    source_lengths[i] = (P_ref[i] - P_ref[static_cast<size_t>(kParents[i])]).norm();
  }
  const double source_leg = leg_length(source_lengths);
  if (!(source_leg > 1e-6)) {
    throw MotionError(motion.source + ": joint map '" + map.name +
                      "' gives zero-length legs in the reference frame");
  }
  const double scale = leg_length(options.lengths) / source_leg;

  MotionClip clip;
  clip.source = motion.source;
  clip.name = std::filesystem::path(motion.source).stem().string();
  clip.fps = 1.0 / motion.frame_time_s;
  clip.lengths = options.lengths;
  clip.frames.resize(motion.num_frames());
  auto fallback = directions(P_ref, rest_directions());
  for (size_t f = 0; f < motion.num_frames(); ++f) {
    const auto G = motion.global_transforms(f);
    const auto P = points_at(G);
    const auto dir = directions(P, fallback);
    fallback = dir;
    BodyPose& pose = clip.frames[f];
    chain(P[kPelvis] * scale, dir, options.lengths, pose.p_world);
    const Eigen::Matrix3d R =
        Wr * G[head_index].linear() * R_ref_head.transpose() * Wr.transpose() * F_ref;
    pose.R_world_head = Eigen::Quaterniond(R).normalized();
  }
  settle_on_ground(clip, options.ground_clearance_m);
  return clip;
}

MotionClip with_lengths(const MotionClip& clip, const BoneLengths& lengths,
                        double ground_clearance_m) {
  MotionClip out = clip;
  out.lengths = lengths;
  const double scale = leg_length(lengths) / std::max(leg_length(clip.lengths), 1e-9);
  auto fallback = rest_directions();
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    const auto dir = directions(clip.frames[f].p_world, fallback);
    fallback = dir;
    chain(clip.frames[f].p_world[kPelvis] * scale, dir, lengths, out.frames[f].p_world);
  }
  settle_on_ground(out, ground_clearance_m);
  return out;
}

MotionClip mirrored(const MotionClip& clip) {
  MotionClip out = clip;
  const Eigen::Matrix3d S = Eigen::Vector3d(1, -1, 1).asDiagonal();
  for (size_t b = 0; b < kNumBodyJoints; ++b) {
    out.lengths[b] = clip.lengths[static_cast<size_t>(kMirror[b])];
  }
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    const BodyPose& in = clip.frames[f];
    BodyPose& o = out.frames[f];
    for (size_t b = 0; b < kNumBodyJoints; ++b) {
      o.p_world[b] = S * in.p_world[static_cast<size_t>(kMirror[b])];
    }
    o.R_world_head = Eigen::Quaterniond(S * in.R_world_head.toRotationMatrix() * S).normalized();
  }
  out.name = clip.name + "_mirror";
  return out;
}

MotionClip with_noise(const MotionClip& clip, double sigma_rad, std::mt19937_64& rng) {
  MotionClip out = clip;
  if (clip.frames.empty() || sigma_rad <= 0.0) return out;
  std::normal_distribution<double> normal(0.0, 1.0);
  const double a = std::exp(-1.0 / (clip.fps * 0.3));
  const double b = std::sqrt(1.0 - a * a);
  std::array<Eigen::Vector3d, kNumBodyJoints> state;
  for (auto& s : state)
    s = sigma_rad * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
  auto fallback = rest_directions();
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    auto dir = directions(clip.frames[f].p_world, fallback);
    fallback = dir;
    for (size_t j = 1; j < kNumBodyJoints; ++j) {
      if (f > 0) {
        state[j] =
            a * state[j] + b * sigma_rad * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
      }
      const double angle = state[j].norm();
      if (angle > 1e-12) dir[j] = Eigen::AngleAxisd(angle, state[j] / angle) * dir[j];
    }
    chain(clip.frames[f].p_world[kPelvis], dir, clip.lengths, out.frames[f].p_world);
  }
  return out;
}

namespace {

// Right-handed axes of a body segment: y from the right joint to the left one, z along
// `from` → `to` made perpendicular to y.
Eigen::Matrix3d segment_axes(const std::array<Eigen::Vector3d, kNumBodyJoints>& p, int left,
                             int right, int from, int to) {
  const auto at = [&](int j) { return p[static_cast<size_t>(j)]; };
  const Eigen::Vector3d y = safe_normalized(at(left) - at(right), Eigen::Vector3d::UnitY());
  const Eigen::Vector3d up = at(to) - at(from);
  const Eigen::Vector3d z = safe_normalized(up - up.dot(y) * y, Eigen::Vector3d::UnitZ());
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return R;
}

}  // namespace

MotionClip with_limbs_of(const MotionClip& clip, const MotionClip& donor, Limbs limbs) {
  MotionClip out = clip;
  if (clip.frames.empty() || donor.frames.empty()) return out;
  // The bones taken (each named by its child joint), and the segment whose axes carry them.
  std::vector<int> bones;
  const bool legs = limbs == Limbs::kLegs;
  if (legs) bones = {kCalfL, kCalfR, kFootL, kFootR, kBallL, kBallR};
  if (limbs == Limbs::kArms || limbs == Limbs::kLeftArm)
    bones.insert(bones.end(), {kLowerarmL, kHandL});
  if (limbs == Limbs::kArms || limbs == Limbs::kRightArm)
    bones.insert(bones.end(), {kLowerarmR, kHandR});
  const auto axes = [legs](const std::array<Eigen::Vector3d, kNumBodyJoints>& p) {
    return legs ? segment_axes(p, kThighL, kThighR, kPelvis, kSpine)
                : segment_axes(p, kUpperarmL, kUpperarmR, kSpine, kNeck);
  };
  auto fallback = rest_directions();
  auto donor_fallback = rest_directions();
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    const auto& p = clip.frames[f].p_world;
    const auto& q = donor.frames[std::min(f, donor.frames.size() - 1)].p_world;
    auto dir = directions(p, fallback);
    fallback = dir;
    const auto donor_dir = directions(q, donor_fallback);
    donor_fallback = donor_dir;
    const Eigen::Matrix3d R = axes(p) * axes(q).transpose();
    for (int b : bones) {
      const auto i = static_cast<size_t>(b);
      dir[i] = R * donor_dir[i];
    }
    chain(p[kPelvis], dir, clip.lengths, out.frames[f].p_world);
  }
  return out;
}

namespace {

// A direction in the chest's axes (x forward, y to the body's left, z up) as an azimuth from the
// left side towards the front (atan2(x, y), so ±π is straight across to the right) and an
// elevation; interpolating these, a left arm kept to azimuths in front and to the side never
// swings through the chest or behind the back on its way between two poses.
struct ChestAngles {
  double azimuth = 0.0, elevation = 0.0;
};

ChestAngles chest_angles(const Eigen::Vector3d& d) {
  return {std::atan2(d.x(), d.y()), std::asin(std::clamp(d.z(), -1.0, 1.0))};
}

Eigen::Vector3d chest_direction(const ChestAngles& a) {
  return {std::sin(a.azimuth) * std::cos(a.elevation), std::cos(a.azimuth) * std::cos(a.elevation),
          std::sin(a.elevation)};
}

// A left arm's pose: the upper arm's direction (shoulder → elbow) and the forearm's (elbow →
// wrist).
struct ArmPose {
  ChestAngles upper, fore;
};

ArmPose random_arm_pose(std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const auto random_unit = [&] {
    for (;;) {
      const Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
      if (v.norm() > 1e-6) return Eigen::Vector3d(v.normalized());
    }
  };
  // Not far behind the back (x ≥ −0.5), and across the body only in front of the chest. The
  // bound is on the azimuth alone, so poses eased between two such keys keep to it as well.
  Eigen::Vector3d upper;
  do {
    upper = random_unit();
  } while (chest_angles(upper).azimuth < -M_PI / 6.0 || chest_angles(upper).azimuth > 0.9 * M_PI);
  // The elbow bends the hand forwards more often than back.
  const Eigen::Vector3d towards = Eigen::Vector3d::UnitX() + 0.8 * random_unit();
  const Eigen::Vector3d bend_direction =
      safe_normalized(towards - towards.dot(upper) * upper, upper.unitOrthogonal());
  const double bend = uniform(rng) * 150.0 * M_PI / 180.0;
  return {chest_angles(upper),
          chest_angles(std::cos(bend) * upper + std::sin(bend) * bend_direction)};
}

ChestAngles between(const ChestAngles& a, const ChestAngles& b, double s) {
  return {a.azimuth + s * (b.azimuth - a.azimuth), a.elevation + s * (b.elevation - a.elevation)};
}

}  // namespace

MotionClip with_random_arms(const MotionClip& clip, Limbs arms, std::mt19937_64& rng) {
  if (arms == Limbs::kLegs) throw std::invalid_argument("with_random_arms: legs are not arms");
  MotionClip out = clip;
  if (clip.frames.empty()) return out;
  const double duration_s = static_cast<double>(clip.frames.size()) / clip.fps;
  std::uniform_real_distribution<double> interval_s(0.35, 1.2);
  // Keyframes (time, pose) of each arm, covering the clip.
  const auto keyframes = [&] {
    std::vector<std::pair<double, ArmPose>> keys;
    for (double t = 0.0;; t += interval_s(rng)) {
      keys.emplace_back(t, random_arm_pose(rng));
      if (t > duration_s) return keys;
    }
  };
  struct Arm {
    int upper_bone, fore_bone;
    double side;  // +1 left, −1 right: the key's y mirrored
    std::vector<std::pair<double, ArmPose>> keys;
  };
  std::vector<Arm> chosen;
  if (arms != Limbs::kRightArm) chosen.push_back({kLowerarmL, kHandL, 1.0, keyframes()});
  if (arms != Limbs::kLeftArm) chosen.push_back({kLowerarmR, kHandR, -1.0, keyframes()});
  auto fallback = rest_directions();
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    const auto& p = clip.frames[f].p_world;
    auto dir = directions(p, fallback);
    fallback = dir;
    const Eigen::Matrix3d R = segment_axes(p, kUpperarmL, kUpperarmR, kSpine, kNeck);
    const double t = static_cast<double>(f) / clip.fps;
    for (const Arm& arm : chosen) {
      size_t k = 0;
      while (k + 2 < arm.keys.size() && arm.keys[k + 1].first <= t)
        ++k;
      const auto& [t0, a] = arm.keys[k];
      const auto& [t1, b] = arm.keys[k + 1];
      const double x = std::clamp((t - t0) / (t1 - t0), 0.0, 1.0);
      const double s = x * x * (3.0 - 2.0 * x);  // eased in and out
      const Eigen::Vector3d mirror(1.0, arm.side, 1.0);
      dir[static_cast<size_t>(arm.upper_bone)] =
          R * chest_direction(between(a.upper, b.upper, s)).cwiseProduct(mirror);
      dir[static_cast<size_t>(arm.fore_bone)] =
          R * chest_direction(between(a.fore, b.fore, s)).cwiseProduct(mirror);
    }
    chain(p[kPelvis], dir, clip.lengths, out.frames[f].p_world);
  }
  return out;
}

MotionClip with_head_turned(const MotionClip& clip, const Eigen::Quaterniond& turn) {
  MotionClip out = clip;
  for (BodyPose& pose : out.frames) {
    const Eigen::Quaterniond head = pose.R_world_head;
    const Eigen::Quaterniond in_world = head * turn * head.conjugate();
    pose.p_world[kHead] =
        pose.p_world[kNeck] + in_world * (pose.p_world[kHead] - pose.p_world[kNeck]);
    pose.R_world_head = (head * turn).normalized();
  }
  return out;
}

MotionClip transformed(const MotionClip& clip, double yaw_rad, const Eigen::Vector3d& shift) {
  MotionClip out = clip;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Quaterniond q(R);
  for (auto& f : out.frames) {
    for (auto& p : f.p_world)
      p = R * p + shift;
    f.R_world_head = (q * f.R_world_head).normalized();
  }
  return out;
}

std::string unrealego_category_for(const std::string& description) {
  std::string d = description;
  std::transform(d.begin(), d.end(), d.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  // Most specific first: "walk backward" is 021, not 020.
  static const std::vector<std::pair<const char*, const char*>> table = {
      {"fall", "002"},     {"roll", "006"},     {"crawl", "007"},      {"lying", "008"},
      {"laying", "008"},   {"sit", "009"},      {"squat", "019"},      {"crouch", "010"},
      {"wrestl", "025"},   {"box", "024"},      {"punch", "024"},      {"soccer", "026"},
      {"kick", "026"},     {"baseball", "027"}, {"basketball", "028"}, {"dribbl", "028"},
      {"football", "029"}, {"golf", "030"},     {"danc", "023"},       {"salsa", "023"},
      {"jump", "001"},     {"hop", "001"},      {"flip", "001"},       {"cartwheel", "003"},
      {"exercis", "003"},  {"stretch", "003"},  {"pull", "004"},       {"sing", "005"},
      {"backward", "021"}, {"sideways", "022"}, {"side step", "022"},  {"turn", "018"},
      {"walk", "020"},     {"run", "020"},      {"jog", "020"},        {"forward", "020"},
      {"getup", "012"},    {"get up", "012"},   {"wave", "017"},       {"reach", "017"},
      {"arm", "017"},      {"climb", "016"},    {"swing", "016"},      {"sword", "016"},
      {"spin", "023"},     {"zombie", "020"},   {"stealth", "020"}};
  for (const auto& [word, id] : table) {
    if (d.find(word) != std::string::npos) return id;
  }
  return "";
}

}  // namespace ego3dpose::sim
