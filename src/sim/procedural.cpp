#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <ego3dpose/sim/procedural.hpp>

namespace ego3dpose::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Matrix3d rx(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Joint angles of one frame (radians). Body axes: x forward, y left, z up.
struct Angles {
  double yaw = 0.0, pelvis_pitch = 0.0, pelvis_roll = 0.0;  // pitch > 0 leans forward
  double spine_bend = 0.0, spine_twist = 0.0;
  double head_yaw = 0.0, head_pitch = 0.0;  // head_pitch > 0 looks down
  // Per side (0 = left, 1 = right).
  double shoulder_flex[2] = {0, 0}, shoulder_abd[2] = {0, 0}, elbow[2] = {0, 0};
  double hip_flex[2] = {0, 0}, hip_abd[2] = {0, 0}, knee[2] = {0, 0}, ankle[2] = {0, 0};
};

// A smooth random curve in [-1, 1]: two sinusoids with random frequencies and phases.
struct Wobble {
  double f1, f2, p1, p2;
  explicit Wobble(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> f(0.1, 0.5), p(0.0, 2 * M_PI);
    f1 = f(rng);
    f2 = f(rng) * 1.7;
    p1 = p(rng);
    p2 = p(rng);
  }
  double operator()(double t) const {
    return 0.6 * std::sin(2 * M_PI * f1 * t + p1) + 0.4 * std::sin(2 * M_PI * f2 * t + p2);
  }
};

// Smooth 0→1→0 bump over a period.
double cycle(double t, double period) {
  return 0.5 - 0.5 * std::cos(2 * M_PI * t / period);
}

void pose_from_angles(const Angles& a, const BoneLengths& lengths, BodyPose& pose) {
  const Eigen::Vector3d down(0, 0, -1), up(0, 0, 1);
  const Eigen::Matrix3d R_pelvis = rz(a.yaw) * ry(a.pelvis_pitch) * rx(a.pelvis_roll);
  const Eigen::Matrix3d R_spine = R_pelvis * ry(a.spine_bend) * rz(a.spine_twist);
  const Eigen::Matrix3d R_head =
      R_spine * ry(0.5 * a.spine_bend) * rz(a.head_yaw) * ry(a.head_pitch);
  std::array<Eigen::Vector3d, kNumBodyJoints> dir;
  dir[kPelvis] = Eigen::Vector3d::Zero();
  dir[kSpine] = R_pelvis * ry(0.5 * a.spine_bend) * up;
  dir[kNeck] = R_spine * up;
  dir[kHead] = R_spine * ry(0.5 * a.spine_bend + 0.5 * a.head_pitch) * up;
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;  // left is +y
    const int ua = side == 0 ? kUpperarmL : kUpperarmR;
    const int la = side == 0 ? kLowerarmL : kLowerarmR;
    const int ha = side == 0 ? kHandL : kHandR;
    const int th = side == 0 ? kThighL : kThighR;
    const int ca = side == 0 ? kCalfL : kCalfR;
    const int fo = side == 0 ? kFootL : kFootR;
    const int ba = side == 0 ? kBallL : kBallR;
    dir[static_cast<size_t>(ua)] = R_spine * Eigen::Vector3d(0, s * 0.96, -0.28).normalized();
    const Eigen::Matrix3d R_arm =
        R_spine * ry(-a.shoulder_flex[side]) * rx(s * (a.shoulder_abd[side] + 6 * kDeg));
    dir[static_cast<size_t>(la)] = R_arm * down;
    const Eigen::Matrix3d R_fore = R_arm * ry(-a.elbow[side]);
    dir[static_cast<size_t>(ha)] = R_fore * down;
    dir[static_cast<size_t>(th)] = R_pelvis * Eigen::Vector3d(0, s * 0.87, -0.5).normalized();
    const Eigen::Matrix3d R_thigh = R_pelvis * ry(-a.hip_flex[side]) * rx(s * a.hip_abd[side]);
    dir[static_cast<size_t>(ca)] = R_thigh * down;
    const Eigen::Matrix3d R_shin = R_thigh * ry(a.knee[side]);
    dir[static_cast<size_t>(fo)] = R_shin * down;
    dir[static_cast<size_t>(ba)] =
        R_shin * ry(-a.ankle[side]) * Eigen::Vector3d(0.9, 0, -0.43).normalized();
  }
  pose.p_world[kPelvis] = Eigen::Vector3d::Zero();
  for (int b = 1; b < kNumBodyJoints; ++b) {
    const auto i = static_cast<size_t>(b);
    pose.p_world[i] = pose.p_world[static_cast<size_t>(body_joint_parent(b))] + lengths[i] * dir[i];
  }
  pose.R_world_head = Eigen::Quaterniond(R_head).normalized();
}

}  // namespace

const char* procedural_motion_name(ProceduralMotion motion) {
  switch (motion) {
    case ProceduralMotion::kWalk:
      return "walk";
    case ProceduralMotion::kTurn:
      return "turn";
    case ProceduralMotion::kCrouch:
      return "crouch";
    case ProceduralMotion::kSquat:
      return "squat";
    case ProceduralMotion::kSit:
      return "sit";
    case ProceduralMotion::kArmRaise:
      return "arm_raise";
    case ProceduralMotion::kReach:
      return "reach";
    case ProceduralMotion::kPunch:
      return "punch";
    case ProceduralMotion::kWave:
      return "wave";
  }
  return "unknown";
}

const std::vector<ProceduralMotion>& all_procedural_motions() {
  static const std::vector<ProceduralMotion> all = {
      ProceduralMotion::kWalk,  ProceduralMotion::kTurn,  ProceduralMotion::kCrouch,
      ProceduralMotion::kSquat, ProceduralMotion::kSit,   ProceduralMotion::kArmRaise,
      ProceduralMotion::kReach, ProceduralMotion::kPunch, ProceduralMotion::kWave};
  return all;
}

ProceduralMotion procedural_motion_from_name(const std::string& name) {
  std::string known;
  for (ProceduralMotion m : all_procedural_motions()) {
    if (name == procedural_motion_name(m)) return m;
    known += std::string(known.empty() ? "" : ", ") + procedural_motion_name(m);
  }
  throw std::invalid_argument("unknown procedural motion '" + name + "' (known: " + known + ")");
}

MotionClip generate_procedural(ProceduralMotion motion, uint64_t seed,
                               const ProceduralOptions& options) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(motion));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  const int side = u(rng) < 0.5 ? 0 : 1;  // the active arm for one-armed motions
  const Wobble look_yaw(rng), look_pitch(rng), sway(rng), arm_idle(rng);
  const double look_pitch_bias = uniform(5, 25) * kDeg;  // people look a little down

  // Motion-specific tempo and amplitudes.
  const double gait_hz = uniform(0.8, 1.05);
  const double stride_deg = uniform(18, 32);
  const double speed = uniform(0.9, 1.5) * gait_hz / 0.9;
  const double yaw_rate = (u(rng) < 0.5 ? -1 : 1) * uniform(30, 80) * kDeg;
  const double period = uniform(2.0, 3.5);
  const double depth = uniform(0.7, 1.0);
  const double punch_hz = uniform(0.9, 1.6);
  const double wave_hz = uniform(1.5, 2.5);
  const double reach_flex = uniform(60, 120) * kDeg;
  const double reach_abd = uniform(-10, 50) * kDeg;

  MotionClip clip;
  clip.name = std::string(procedural_motion_name(motion)) + "_" + std::to_string(seed);
  clip.source = "procedural";
  clip.category = procedural_motion_name(motion);
  clip.fps = options.fps;
  clip.lengths = options.lengths;
  const auto frames =
      static_cast<size_t>(std::max(1.0, std::round(options.duration_s * options.fps)));
  clip.frames.resize(frames);
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  const double dt = 1.0 / options.fps;
  for (size_t f = 0; f < frames; ++f) {
    const double t = static_cast<double>(f) * dt;
    Angles a;
    a.head_yaw = 25 * kDeg * look_yaw(t);
    a.head_pitch = look_pitch_bias + 12 * kDeg * look_pitch(t);
    a.pelvis_roll = 2 * kDeg * sway(t);
    for (int s = 0; s < 2; ++s) {
      a.shoulder_abd[s] = 4 * kDeg * (1 + arm_idle(t + s));
      a.elbow[s] = 12 * kDeg;
      a.knee[s] = 4 * kDeg;
    }
    double forward_speed = 0.0;
    double turn = 0.0;
    switch (motion) {
      case ProceduralMotion::kWalk:
      case ProceduralMotion::kTurn: {
        const double phase = 2 * M_PI * gait_hz * t;
        const double stride = motion == ProceduralMotion::kWalk ? stride_deg : 0.4 * stride_deg;
        for (int s = 0; s < 2; ++s) {
          const double ph = phase + (s == 0 ? 0.0 : M_PI);
          a.hip_flex[s] = (stride * std::sin(ph) + 5) * kDeg;
          a.knee[s] = (5 + 45 * std::max(0.0, std::sin(ph + 0.5 * M_PI))) * kDeg;
          a.ankle[s] = 8 * kDeg * std::sin(ph - 0.5);
          a.shoulder_flex[s] = -0.8 * stride * std::sin(ph) * kDeg;
          a.elbow[s] = (15 + 10 * std::max(0.0, -std::sin(ph))) * kDeg;
        }
        a.pelvis_pitch = 4 * kDeg;
        a.spine_twist = 4 * kDeg * std::sin(phase);
        if (motion == ProceduralMotion::kWalk) {
          forward_speed = speed;
          turn = 0.15 * yaw_rate * std::sin(2 * M_PI * t / 5.0);
        } else {
          turn = yaw_rate;
        }
        break;
      }
      case ProceduralMotion::kCrouch:
      case ProceduralMotion::kSquat: {
        const double c = depth * cycle(t, period);
        const bool squat = motion == ProceduralMotion::kSquat;
        for (int s = 0; s < 2; ++s) {
          a.hip_flex[s] = (squat ? 100 : 80) * kDeg * c;
          a.knee[s] = (squat ? 125 : 110) * kDeg * c + 4 * kDeg;
          a.ankle[s] = -(squat ? 35 : 30) * kDeg * c;
          a.hip_abd[s] = (squat ? 12 : 6) * kDeg * c;
          a.shoulder_flex[s] = squat ? 85 * kDeg * c : 20 * kDeg * c;
          a.elbow[s] = (squat ? 10 : 40) * kDeg + 20 * kDeg * c;
        }
        a.pelvis_pitch = (squat ? 30 : 40) * kDeg * c;
        a.spine_bend = (squat ? 5 : 15) * kDeg * c;
        a.head_pitch -= 0.5 * a.pelvis_pitch;
        break;
      }
      case ProceduralMotion::kSit: {
        // Standing, then sitting down on the ground with the legs in front, and back up.
        const double c = std::min(1.0, 1.6 * cycle(t, 2.0 * period));
        for (int s = 0; s < 2; ++s) {
          a.hip_flex[s] = 95 * kDeg * c;
          a.knee[s] = (4 + 70 * std::sin(M_PI * c)) * kDeg + 25 * kDeg * c;
          a.ankle[s] = -10 * kDeg * c;
          a.hip_abd[s] = 10 * kDeg * c;
          a.shoulder_flex[s] = 25 * kDeg * c;
          a.elbow[s] = (15 + 30 * c) * kDeg;
        }
        a.pelvis_pitch = -5 * kDeg * c + 20 * kDeg * std::sin(M_PI * c);
        a.spine_bend = 15 * kDeg * c;
        break;
      }
      case ProceduralMotion::kArmRaise: {
        const double c = cycle(t, period);
        const bool both = (seed % 2) == 0;
        for (int s = 0; s < 2; ++s) {
          const double cs = both ? c : cycle(t + (s == 0 ? 0.0 : 0.5 * period), period);
          if ((seed / 2) % 2 == 0) {
            a.shoulder_abd[s] = 160 * kDeg * cs;  // sideways
          } else {
            a.shoulder_flex[s] = 165 * kDeg * cs;  // forward
          }
          a.elbow[s] = 10 * kDeg;
        }
        break;
      }
      case ProceduralMotion::kReach: {
        const double c = cycle(t, period);
        a.shoulder_flex[side] = reach_flex * c;
        a.shoulder_abd[side] = reach_abd * c;
        a.elbow[side] = (70 - 60 * c) * kDeg;
        a.spine_bend = 20 * kDeg * c * (reach_flex < 80 * kDeg ? 1.5 : 0.5);
        a.spine_twist = (side == 0 ? -1 : 1) * 15 * kDeg * c;
        a.head_pitch += 10 * kDeg * c;
        break;
      }
      case ProceduralMotion::kPunch: {
        // Guard, then alternate straight punches.
        for (int s = 0; s < 2; ++s) {
          const double ph = std::fmod(punch_hz * t + (s == 0 ? 0.0 : 0.5), 1.0);
          const double ext = ph < 0.25 ? std::sin(2 * M_PI * ph) : 0.0;  // quick out and back
          a.shoulder_flex[s] = (45 + 45 * ext) * kDeg;
          a.shoulder_abd[s] = (15 - 10 * ext) * kDeg;
          a.elbow[s] = (125 - 115 * ext) * kDeg;
          a.hip_flex[s] = 12 * kDeg;
          a.knee[s] = 20 * kDeg;
          a.ankle[s] = -8 * kDeg;
        }
        a.spine_twist = 12 * kDeg * std::sin(2 * M_PI * punch_hz * t);
        a.pelvis_pitch = 6 * kDeg;
        break;
      }
      case ProceduralMotion::kWave: {
        const double up_c = std::min(1.0, 2.0 * cycle(t, 2.0 * period));
        a.shoulder_abd[side] = 140 * kDeg * up_c;
        a.shoulder_flex[side] = 20 * kDeg * up_c;
        a.elbow[side] = (30 + 50 * up_c + 25 * up_c * std::sin(2 * M_PI * wave_hz * t)) * kDeg;
        break;
      }
    }
    yaw += turn * dt;
    position += forward_speed * dt * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
    a.yaw = yaw;
    BodyPose& pose = clip.frames[f];
    pose_from_angles(a, options.lengths, pose);
    // Put the body's lowest point on the ground every frame.
    const Eigen::Vector3d shift =
        position + Eigen::Vector3d(0, 0, -ground_margin(pose, options.ground_clearance_m));
    for (auto& p : pose.p_world)
      p += shift;
  }
  clip.unrealego_category = [&] {
    switch (motion) {
      case ProceduralMotion::kWalk:
        return "020";
      case ProceduralMotion::kTurn:
        return "018";
      case ProceduralMotion::kCrouch:
        return "010";
      case ProceduralMotion::kSquat:
        return "019";
      case ProceduralMotion::kSit:
        return "009";
      case ProceduralMotion::kPunch:
        return "024";
      default:
        return "017";
    }
  }();
  return clip;
}

}  // namespace ego3dpose::sim
