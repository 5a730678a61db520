#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/capture/v4l2_device.hpp>
#include <ego3dpose/capture/v4l2_source.hpp>
#include <ego3dpose/core/config_reader.hpp>

namespace ego3dpose::capture {

const char* to_string(SourceKind kind) {
  switch (kind) {
    case SourceKind::kV4l2Pair:
      return "v4l2_pair";
    case SourceKind::kV4l2SideBySide:
      return "v4l2_sbs";
    case SourceKind::kReplayFolder:
      return "replay_folder";
    case SourceKind::kReplayEuroc:
      return "replay_euroc";
    case SourceKind::kSynthetic:
      return "synthetic";
  }
  return "?";
}

int64_t CaptureConfig::frame_period_ns() const {
  return fps > 0 ? static_cast<int64_t>(1e9 / fps) : 0;
}

void CaptureConfig::load(ConfigReader& reader) {
  std::string kind = to_string(source);
  reader.get("source", kind);
  if (kind == "v4l2_pair") {
    source = SourceKind::kV4l2Pair;
    devices = {"/dev/video0", "/dev/video2"};  // a UVC camera's odd node is its metadata node
  } else if (kind == "v4l2_sbs") {
    source = SourceKind::kV4l2SideBySide;
  } else if (kind == "replay_folder") {
    source = SourceKind::kReplayFolder;
  } else if (kind == "replay_euroc") {
    source = SourceKind::kReplayEuroc;
  } else if (kind == "synthetic") {
    source = SourceKind::kSynthetic;
  } else {
    reader.fail("source",
                "must be v4l2_pair, v4l2_sbs, replay_folder, replay_euroc or synthetic, "
                "got '" +
                    kind + "'");
  }
  reader.get("devices", devices);
  if (source == SourceKind::kV4l2Pair) {
    reader.check(devices.size() == 2, "devices", "needs two devices [left, right] for v4l2_pair");
  } else if (source == SourceKind::kV4l2SideBySide) {
    reader.check(devices.size() == 1, "devices", "needs exactly one device for v4l2_sbs");
  }
  reader.get("pixel_format", pixel_format);
  reader.check(fourcc_from_name(pixel_format) != 0, "pixel_format",
               "must be mjpeg or yuyv, got '" + pixel_format + "'");
  reader.get("width", width);
  reader.get("height", height);
  reader.check(width > 0 && width <= 16384, "width", "must be between 1 and 16384");
  reader.check(height > 0 && height <= 16384, "height", "must be between 1 and 16384");
  reader.check(source != SourceKind::kV4l2SideBySide || width % 2 == 0, "width",
               "must be even for a side-by-side camera (split at half width)");
  reader.get("fps", fps);
  reader.check(fps > 0 && fps <= 1000, "fps", "must be in (0, 1000]");
  reader.get("buffer_count", buffer_count);
  reader.check(buffer_count >= 2 && buffer_count <= 32, "buffer_count", "must be 2..32");
  reader.get("swap_lr", swap_lr);
  reader.get("pair_tolerance", pair_tolerance);
  reader.check(
      pair_tolerance > 0 && pair_tolerance <= 1, "pair_tolerance",
      "must be in (0, 1] frame periods (0.5 pairs nearest frames of free-running cameras)");
  reader.get("frames_in_flight", frames_in_flight);
  reader.check(frames_in_flight >= 1 && frames_in_flight <= 16, "frames_in_flight",
               "must be 1..16");
  reader.get("no_signal_after_ms", no_signal_after_ms);
  reader.check(no_signal_after_ms > 0, "no_signal_after_ms", "must be positive");
  reader.get("retry_initial_ms", retry_initial_ms);
  reader.check(retry_initial_ms > 0, "retry_initial_ms", "must be positive");
  reader.get("retry_max_ms", retry_max_ms);
  reader.check(retry_max_ms >= retry_initial_ms, "retry_max_ms", "must be >= retry_initial_ms");
  reader.get("timestamp_resync_frames", timestamp_resync_frames);
  reader.check(timestamp_resync_frames >= 1, "timestamp_resync_frames", "must be at least 1");

  ConfigReader replay = reader.child("replay");
  if (source == SourceKind::kReplayFolder || source == SourceKind::kReplayEuroc) {
    replay.require("path", replay_path);
  } else {
    replay.get("path", replay_path);
  }
  replay.get("rate", replay_rate);
  replay.check(replay_rate >= 0, "rate", "must be >= 0 (0: as fast as possible)");
  replay.get("loop", replay_loop);
}

YAML::Node CaptureConfig::to_yaml() const {
  YAML::Node node;
  node["source"] = to_string(source);
  for (const std::string& d : devices)
    node["devices"].push_back(d);
  node["pixel_format"] = pixel_format;
  node["width"] = width;
  node["height"] = height;
  node["fps"] = fmt::format("{:g}", fps);
  node["buffer_count"] = buffer_count;
  node["swap_lr"] = swap_lr;
  node["pair_tolerance"] = fmt::format("{:g}", pair_tolerance);
  node["frames_in_flight"] = frames_in_flight;
  node["no_signal_after_ms"] = no_signal_after_ms;
  node["retry_initial_ms"] = retry_initial_ms;
  node["retry_max_ms"] = retry_max_ms;
  node["timestamp_resync_frames"] = timestamp_resync_frames;
  node["replay"]["path"] = replay_path;
  node["replay"]["rate"] = fmt::format("{:g}", replay_rate);
  node["replay"]["loop"] = replay_loop;
  return node;
}

std::unique_ptr<FrameSource> make_frame_source(const CaptureConfig& config, Syscalls& sys) {
  if (config.source == SourceKind::kReplayFolder) {
    FolderReplaySource::Options options;
    options.folder = config.replay_path;
    options.rate_hz = config.replay_rate;
    options.loop = config.replay_loop;
    options.frames_in_flight = config.frames_in_flight;
    return std::make_unique<FolderReplaySource>(options, monotonic_clock());
  }
  if (config.source == SourceKind::kV4l2Pair || config.source == SourceKind::kV4l2SideBySide) {
    return std::make_unique<V4l2Source>(config, sys);
  }
  throw std::invalid_argument(std::string("make_frame_source: capture.source ") +
                              to_string(config.source) + " is built by its own module");
}

}  // namespace ego3dpose::capture
