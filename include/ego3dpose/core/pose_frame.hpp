#pragma once
// What the estimator produces per stereo frame and publishers send (DESIGN "Data flow").
// Plain values: cheap to copy, shared read-only between publishers as shared_ptr<const PoseFrame>.

#include <array>
#include <cstdint>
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
  bool valid = false;       // false: no signal or a dropped frame; joints are stale or zero
  float confidence = 0.0f;  // 0..1, from the limb directions' norms (see docs/model.md)
};

// Periodic health report the pipeline sends to clients and logs.
struct PipelineStatus {
  int64_t time_ns = 0;
  std::string state = "starting";  // starting, running, no_signal, stopping
  std::string source;              // e.g. "v4l2 /dev/video0+/dev/video2", "replay DIR"
  double frames_in_per_s = 0.0;
  double frames_out_per_s = 0.0;
  double latency_p50_ms = 0.0;     // capture timestamp → publish
  double latency_p99_ms = 0.0;
  std::map<std::string, uint64_t> drops;  // by reason: stale, unpaired, corrupt, ...
  uint32_t clients = 0;
};

}  // namespace ego3dpose
