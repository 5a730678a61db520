#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/pipeline/euroc_replay.hpp>

namespace ego3dpose::pipeline {

EurocReplay make_euroc_replay(const capture::CaptureConfig& config, capture::Clock& clock) {
  data::EurocSequence sequence = data::read_euroc(config.replay_path);
  if (sequence.unpaired > 0) {
    log::get("pipeline")
        ->warn("{}: {} images have no partner in the other camera; skipped", config.replay_path,
               sequence.unpaired);
  }
  capture::FolderReplaySource::Options options;
  options.folder = config.replay_path;
  options.rate_hz = config.replay_rate;
  options.loop = config.replay_loop;
  options.frames_in_flight = config.frames_in_flight;
  options.pairs.reserve(sequence.timestamps_ns.size());
  for (size_t i = 0; i < sequence.timestamps_ns.size(); ++i) {
    options.pairs.push_back({sequence.image_paths[0][i], sequence.image_paths[1][i]});
  }
  options.kind = "euroc replay";
  // Each frame carries its recorded time, which its IMU samples are timed against; the replay
  // keeps its own pace (recorded_ns paces only with a speed).
  options.recorded_ns = sequence.timestamps_ns;
  EurocReplay out;
  out.rig = std::move(sequence.rig);
  out.imu = std::move(sequence.imu);
  out.frame_times_ns = sequence.timestamps_ns;
  out.source = std::make_unique<capture::FolderReplaySource>(std::move(options), clock);
  return out;
}

}  // namespace ego3dpose::pipeline
