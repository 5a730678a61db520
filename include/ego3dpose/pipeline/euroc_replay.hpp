#pragma once
// Replay of a recorded sequence in the EuRoC / TUM-VI layout (src/data's reader) through the
// capture module's replay source: the same pacing, looping and drop counting as a folder replay,
// with the recording's own cameras.

#include <memory>
#include <vector>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/imu.hpp>
#include <ego3dpose/core/rig.hpp>

namespace ego3dpose::pipeline {

struct EurocReplay {
  std::unique_ptr<capture::FrameSource> source;
  StereoRig rig;                        // from the sequence's sensor.yaml files
  std::vector<ImuSample> imu;           // mav0/imu0/data.csv, empty without one
  std::vector<int64_t> frame_times_ns;  // each pair's recorded time (StereoFrame::recorded_ns)
};

// Reads `config.replay_path` (throws DatasetError naming the file on a bad sequence).
EurocReplay make_euroc_replay(const capture::CaptureConfig& config, capture::Clock& clock);

}  // namespace ego3dpose::pipeline
