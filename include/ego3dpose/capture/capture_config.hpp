#pragma once
// The `capture` section of the config: which source, which devices, which format.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::capture {

class FrameSource;
class Syscalls;

// kReplayEuroc and kSynthetic are configured here but built by the modules that own them
// (src/data's EuRoC reader, src/sim's renderer), not by make_frame_source.
enum class SourceKind { kV4l2Pair, kV4l2SideBySide, kReplayFolder, kReplayEuroc, kSynthetic };

struct CaptureConfig {
  SourceKind source = SourceKind::kV4l2SideBySide;
  // v4l2_pair: [left, right]; v4l2_sbs: [device]. Prefer /dev/v4l/by-id/... paths.
  std::vector<std::string> devices{"/dev/video0"};
  std::string pixel_format = "mjpeg";  // mjpeg | yuyv
  int width = 2560;                    // of one device's frame (SBS: both eyes)
  int height = 960;
  double fps = 30.0;
  int buffer_count = 4;           // driver (MMAP) buffers per device
  bool swap_lr = false;           // v4l2_sbs: the left half is the right eye
  double pair_tolerance = 0.5;    // v4l2_pair: max |Δt| of a pair, in frame periods
  int frames_in_flight = 2;       // pairs a consumer may hold at once (sizes the pool)
  int no_signal_after_ms = 1000;  // no pair for this long reports no_signal
  int retry_initial_ms = 100;     // back-off of reopening a vanished camera
  int retry_max_ms = 1000;
  int timestamp_resync_frames = 30;  // consecutive bad timestamps accepted as a new timeline
  // replay_folder
  std::string replay_path;
  double replay_rate = 30.0;  // frames per second; 0 = as fast as possible
  bool replay_loop = false;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
  int64_t frame_period_ns() const;
};

const char* to_string(SourceKind kind);

// The source the config names, for the kinds this module builds (V4L2 and replay_folder; throws
// std::invalid_argument for the others). V4L2 sources make their calls through `sys`, which must
// outlive the source.
std::unique_ptr<FrameSource> make_frame_source(const CaptureConfig& config, Syscalls& sys);

}  // namespace ego3dpose::capture
