#include "sources.hpp"

#include <fmt/format.h>

#include <ego3dpose/capture/iio_syscalls.hpp>
#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/euroc_replay.hpp>
#include <ego3dpose/pipeline/synthetic_source.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::app {

void check_source_matches_rig(const AppConfig& config, const std::string& config_file) {
  const capture::CaptureConfig& c = config.capture;
  const bool sbs = c.source == capture::SourceKind::kV4l2SideBySide;
  if (!sbs && c.source != capture::SourceKind::kV4l2Pair) return;
  const StereoRig rig = load_rig(config.rig);
  const int eye_width = sbs ? c.width / 2 : c.width;
  const std::string frames =
      sbs ? fmt::format("capture.width x capture.height {}x{} (v4l2_sbs: two {}x{} eyes)", c.width,
                        c.height, eye_width, c.height)
          : fmt::format("capture.width x capture.height {}x{} (v4l2_pair: each camera's frame)",
                        c.width, c.height);
  for (const auto* camera : {rig.left.get(), rig.right.get()}) {
    if (camera->width() == eye_width && camera->height() == c.height) continue;
    throw ConfigError(fmt::format(
        "{}: {} does not match rig '{}' ({}), whose {} camera is calibrated at {}x{}: no frame "
        "could be used. Set capture.width/height to the mode the rig was calibrated in, or "
        "point `rig` at your cameras' calibration (docs/cameras.md)",
        config_file, frames, rig.name, config.rig, camera == rig.left.get() ? "left" : "right",
        camera->width(), camera->height()));
  }
}

SourceSetup make_source(const AppConfig& config, capture::Syscalls& sys,
                        capture::IioSyscalls* iio) {
  SourceSetup setup;
  const StereoRig rig = load_rig(config.rig);
  switch (config.capture.source) {
    case capture::SourceKind::kSynthetic: {
      sim::SynthConfig synth;
      if (!config.synthetic.synth_config.empty()) {
        ConfigReader reader = ConfigReader::from_file(config.synthetic.synth_config);
        synth.load(reader);
        reader.warn_unknown_keys();
      }
      pipeline::SyntheticSource::Options options;
      options.rate_hz = config.synthetic.rate_hz;
      options.seed = config.synthetic.seed;
      options.image_size = config.preproc.output_size;
      options.frames_in_flight = config.capture.frames_in_flight;
      auto source = std::make_unique<pipeline::SyntheticSource>(synth, rig, options,
                                                                capture::monotonic_clock());
      setup.rig = source->rig();
      setup.source = std::move(source);
      return setup;
    }
    case capture::SourceKind::kReplayEuroc: {
      auto replay = pipeline::make_euroc_replay(config.capture, capture::monotonic_clock());
      setup.rig = std::move(replay.rig);
      setup.source = std::move(replay.source);
      if (config.wearer.imu != "none" && !replay.imu.empty()) {
        auto gravity = std::make_unique<pipeline::RecordedGravity>(
            replay.imu, replay.frame_times_ns,
            "the IMU of " + config.capture.replay_path + " (mav0/imu0)");
        log::get("pipeline")
            ->info("{}: {} samples; down for {} of its {} frames", gravity->describe(),
                   replay.imu.size(), gravity->frames_with_down(), replay.frame_times_ns.size());
        setup.gravity = std::move(gravity);
      }
      return setup;
    }
    default: {
      setup.rig = rig;
      setup.source = capture::make_frame_source(config.capture, sys);
      const bool cameras = config.capture.source == capture::SourceKind::kV4l2Pair ||
                           config.capture.source == capture::SourceKind::kV4l2SideBySide;
      if (cameras && config.wearer.imu != "none") {
        capture::IioImuOptions imu;
        imu.device = config.wearer.imu == "auto" ? "" : config.wearer.imu;
        imu.rate_hz = config.wearer.imu_rate_hz;
        Eigen::Matrix3d R_device_from_imu;
        for (int i = 0; i < 9; ++i)
          R_device_from_imu(i / 3, i % 3) = config.wearer.imu_rotation[static_cast<size_t>(i)];
        // It keeps looking (an IMU plugged in later is found); until then poses have no down.
        setup.gravity = std::make_unique<pipeline::LiveGravity>(
            iio ? *iio : capture::real_iio_syscalls(), imu, R_device_from_imu);
      }
      return setup;
    }
  }
}

}  // namespace ego3dpose::app
