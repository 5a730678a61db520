#pragma once
// One named spdlog logger per module ("core", "preproc", "model", "capture", ...).
//
// Levels come from the config's `logging` section and are then overridden by the SPDLOG_LEVEL
// environment variable (spdlog's syntax: "debug" or "info,capture=debug").
// Thread contract: thread-safe (spdlog's registry and loggers are).

#include <map>
#include <memory>
#include <string>

#include <spdlog/spdlog.h>

namespace YAML {
class Node;
}

namespace ego3dpose {

class ConfigReader;

struct LoggingConfig {
  std::string level = "info";                 // default for every module
  std::map<std::string, std::string> modules;  // per-module overrides

  void load(ConfigReader& reader);
  // The effective values, for printing the config at start-up.
  YAML::Node to_yaml() const;
};

namespace log {

// The module's logger, created on first use with the configured level.
std::shared_ptr<spdlog::logger> get(const std::string& module);
// Applies a logging config to existing and future loggers, then SPDLOG_LEVEL on top.
// Throws ConfigError for an unknown level name.
void configure(const LoggingConfig& config);

}  // namespace log
}  // namespace ego3dpose
