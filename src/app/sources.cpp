#include "sources.hpp"

#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/euroc_replay.hpp>
#include <ego3dpose/pipeline/synthetic_source.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::app {

SourceSetup make_source(const AppConfig& config, capture::Syscalls& sys) {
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
      return setup;
    }
    default:
      setup.rig = rig;
      setup.source = capture::make_frame_source(config.capture, sys);
      return setup;
  }
}

}  // namespace ego3dpose::app
