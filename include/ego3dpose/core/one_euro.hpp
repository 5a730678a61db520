#pragma once
// Temporal smoothing of the estimated joints: the One Euro filter (Casiez, Roussel, Vogel, CHI
// 2012) per joint, timed by capture timestamps. Slow movements are smoothed hard (a low cutoff
// removes jitter); fast ones follow closely (the cutoff rises with speed, so lag stays small).
//
// The derivative is the joint's 3D speed (one cutoff per joint, the same along every axis), so
// smoothing does not depend on how the camera frame happens to be oriented.

#include <array>
#include <cstdint>

#include <ego3dpose/core/pose_frame.hpp>

namespace YAML {
class Node;
}

namespace ego3dpose {

class ConfigReader;

struct SmoothingConfig {
  bool enabled = false;
  double min_cutoff_hz = 1.5;  // cutoff at rest: lower = smoother, more lag when slow
  double beta = 0.5;           // cutoff rise per m/s of joint speed: higher = less lag when fast
  double d_cutoff_hz = 1.0;    // smoothing of the speed estimate itself
  // A gap longer than this (no signal, dropped frames) restarts the filter on the next pose.
  double reset_after_s = 0.5;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

// Thread contract: thread-bound (one stream of poses).
class PoseSmoother {
 public:
  explicit PoseSmoother(const SmoothingConfig& config) : config_(config) {}
  // Smooths pose.joints_m in place. Invalid poses pass unchanged and restart the filter; so do
  // timestamps that go back or jump by more than reset_after_s.
  void apply(PoseFrame& pose);
  void reset() { primed_ = false; }

 private:
  SmoothingConfig config_;
  bool primed_ = false;
  int64_t last_ns_ = 0;
  std::array<float, unrealego::kNumJoints * 3> position_{};
  std::array<double, unrealego::kNumJoints> speed_{};
};

}  // namespace ego3dpose
