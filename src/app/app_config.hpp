#pragma once
// The config file of `ego3dposed` and `ego3dpose` (config/ego3dpose.yaml): one typed section per
// module, loaded with messages that name the key, printed in full at start-up.

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/one_euro.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/publish/publish_config.hpp>
#include <ego3dpose/publish/vmc.hpp>

namespace CLI {
class App;
}

namespace ego3dpose::app {

// The live synthetic source (`capture.source: synthetic`).
struct SyntheticSourceConfig {
  std::string synth_config;  // a synth config file (config/synth/*.yaml); "" = defaults
  uint64_t seed = 1;
  double rate_hz = 15.0;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

// Who wears the headset and what it senses besides the cameras (issue 35; docs/config.md).
struct WearerConfig {
  // imu: "auto" reads the IMU a source has (an EuRoC recording's mav0/imu0; with cameras, the
  // first Linux IIO IMU), "none" ignores it; an IIO device ("iio:device2") or driver name
  // ("bmi160") picks that IIO IMU.
  std::string imu = "auto";
  double imu_rate_hz = 200.0;  // asked of an IIO IMU's driver
  // The IIO IMU's axes in the rig's device frame as mounted: R_device_from_imu, row-major.
  std::array<double, 9> imu_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};
  // Standing height (m), read by a model with model.lifter.height_input; 0 = not given.
  double height_m = 0.0;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

struct AppConfig {
  LoggingConfig logging;
  // Calibration is kept apart from tuning: the rig file holds the cameras.
  std::string rig = "config/rigs/glasses-kb-1024.yaml";
  preproc::PreprocConfig preproc;
  capture::CaptureConfig capture;
  SyntheticSourceConfig synthetic;
  model::PoseEstimatorConfig model;
  SmoothingConfig smoothing;
  WearerConfig wearer;
  publish::PublishConfig publish;
  publish::VmcConfig vmc;
  pipeline::PipelineConfig pipeline;

  YAML::Node to_yaml() const;
};

// Loads and validates; relative paths are resolved against the config file's folder (or its
// parent, so that "config/..." works from the repository root). Unknown keys are logged as
// warnings. Throws ConfigError.
AppConfig load_app_config(const std::string& path,
                          const std::vector<std::pair<std::string, std::string>>& overrides = {});

// A path from the config resolved as load_app_config does: beside the config file, else beside
// its folder, else relative to the working folder; absolute paths as they are.
std::string resolve_config_path(const std::string& config_file, const std::string& path);

// --- `--set KEY=VALUE` overrides of a YAML config (`ego3dpose train`, `eval`) -----------------

// Adds the repeatable `--set KEY=VALUE` option to `cmd`; each occurrence is appended to `out`.
void add_set_option(CLI::App& cmd, std::vector<std::string>& out);
// "a.b=value" → ("a.b", "value"), split at the first '=' (the value is YAML). Throws ConfigError
// naming the argument when it has no '=' or nothing before it.
ConfigReader::Overrides parse_set_options(const std::vector<std::string>& assignments);
// `text` as a YAML scalar that reads back as exactly that string, for override values that are
// not meant as YAML (a folder named "yes" or "a: b" stays a string).
std::string yaml_string(const std::string& text);

}  // namespace ego3dpose::app
