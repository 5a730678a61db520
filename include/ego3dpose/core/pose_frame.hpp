#pragma once
// What the estimator produces per stereo frame and publishers send (DESIGN "Data flow").
// Plain values: cheap to copy, shared read-only between publishers as shared_ptr<const PoseFrame>.

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <string>

#include <ego3dpose/core/skeleton.hpp>

namespace ego3dpose {

// CLOCK_MONOTONIC nanoseconds at each stage boundary (0 = not reached).
struct StageTimes {
  int64_t capture_ns = 0;       // driver timestamp of the (left) frame
  int64_t dequeued_ns = 0;      // taken from the capture queue by the inference thread
  int64_t preprocessed_ns = 0;  // preprocessing done
  int64_t inferred_ns = 0;      // network done
  int64_t published_ns = 0;     // handed to the publishers
};

struct PoseFrame {
  uint64_t sequence = 0;  // stereo frame sequence number from the source
  StageTimes times;
  // 16 joints × (x, y, z), metres, pelvis-relative, axes of the left camera (OpenCV: x right,
  // y down, z forward), reference §1.1 joint order.
  std::array<float, unrealego::kNumJoints * 3> joints_m{};
  // 14 limbs × (x, y, z): the Stereo Matcher's raw (unnormalised) parent→child direction.
  std::array<float, unrealego::kNumLimbs * 3> limb_directions{};
  bool valid = false;  // false: no signal or a dropped frame; joints are stale or zero
  // 0..1: the mean of joint_confidence where the model states it, else from the limb directions'
  // norms (docs/model.md "Per-joint confidence").
  float confidence = 0.0f;
  // Per joint (reference §1.1 order): the expected error in millimetres, and the chance that the
  // joint lies within 10 cm of the truth, from the model's joint error tables
  // (core/joint_errors.hpp); NaN where the model states none.
  std::array<float, unrealego::kNumJoints> joint_error_mm = nan_per_joint();
  std::array<float, unrealego::kNumJoints> joint_confidence = nan_per_joint();
  // The network's 2D joints: left eye's 16 × (u, v), then the right eye's, in pixels of its
  // S×S input images (centre of the top-left pixel = (0, 0)). NaN where the network has no 2D
  // estimate (the head has no heatmap; variants without joint heatmaps have none at all).
  std::array<float, 2 * unrealego::kNumJoints* 2> joints_2d_px = nan_joints_2d();
  // Unit down (towards the ground) in the rig's device frame (x right, y down, z forward, as the
  // calibration's) at the capture time, from the headset's IMU; NaN when it is not known (no IMU,
  // or it stalled). The lifter reads it when its model has gravity_input.
  std::array<float, 3> down_device = nan_down();
  bool has_down() const { return down_device[0] == down_device[0]; }
  // The same down in the joints' axes (the left camera's): what turns the pose upright. NaN when
  // not known.
  std::array<float, 3> down_joints = nan_down();

  static constexpr std::array<float, unrealego::kNumJoints> nan_per_joint() {
    std::array<float, unrealego::kNumJoints> a{};
    for (float& v : a)
      v = std::numeric_limits<float>::quiet_NaN();
    return a;
  }

  static constexpr std::array<float, 3> nan_down() {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    return {nan, nan, nan};
  }
  static constexpr std::array<float, 2 * unrealego::kNumJoints * 2> nan_joints_2d() {
    std::array<float, 2 * unrealego::kNumJoints * 2> a{};
    for (float& v : a)
      v = std::numeric_limits<float>::quiet_NaN();
    return a;
  }
};

// What the network saw, for the viewer page: both input images as JPEG and the 2D joints drawn
// over them. Made a few times per second, only while a viewer asks for it.
struct PreviewFrame {
  uint64_t sequence = 0;
  int64_t capture_ns = 0;
  int width = 0;  // of each input image
  int height = 0;
  std::string left_jpeg;
  std::string right_jpeg;
  std::array<float, 2 * unrealego::kNumJoints* 2> joints_2d_px = PoseFrame::nan_joints_2d();
};

// Periodic health report the pipeline sends to clients and logs.
struct PipelineStatus {
  int64_t time_ns = 0;
  std::string state = "starting";  // starting, running, no_signal, stopping
  std::string source;              // e.g. "v4l2 /dev/video0+/dev/video2", "replay DIR"
  double frames_in_per_s = 0.0;
  double frames_out_per_s = 0.0;
  double latency_p50_ms = 0.0;  // capture timestamp → publish
  double latency_p99_ms = 0.0;
  std::map<std::string, uint64_t> drops;  // by reason: stale, unpaired, corrupt, ...
  uint32_t clients = 0;
  // The publisher's counters (refused, stalled, ...: docs/protocol.md "status"); filled in by
  // the server, like `clients`.
  std::map<std::string, uint64_t> connections;
  // With an IMU in the loop: poses_without_down (camera-only poses since the start) and the IMU's
  // own counters (a live one's connected, samples, rejected, losses). Empty without an IMU.
  std::map<std::string, uint64_t> imu;
};

}  // namespace ego3dpose
