#pragma once
// The `ego3dpose` / `ego3dposed` config file (config/ego3dpose.yaml): one typed section per
// module, loaded with messages that name the key, printed in full at start-up.
// Later modules (model, capture, publish) add their sections here.

#include <string>

#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace ego3dpose::app {

struct AppConfig {
  LoggingConfig logging;
  // Calibration is kept apart from tuning: the rig file holds the cameras.
  std::string rig = "config/rigs/glasses-kb-1024.yaml";
  preproc::PreprocConfig preproc;

  YAML::Node to_yaml() const;
};

// Loads and validates; relative paths are resolved against the config file's folder. Unknown
// keys are logged as warnings. Throws ConfigError.
AppConfig load_app_config(const std::string& path);

}  // namespace ego3dpose::app
