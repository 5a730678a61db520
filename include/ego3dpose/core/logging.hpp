#pragma once
// One named spdlog logger per module ("core", "preproc", "model", "capture", ...).
//
// Levels come from the config's `logging` section and are then overridden by the SPDLOG_LEVEL
// environment variable (spdlog's syntax: "debug" or "info,capture=debug").
// Thread contract: thread-safe (spdlog's registry and loggers are).

#include <climits>
#include <cstdint>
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
  std::string level = "info";                  // default for every module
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

// Allows one message per interval and counts the rest, for conditions that can repeat every
// frame (a rejected frame, a failing stage): the journal gets a line every few seconds with the
// count held back, not 30 lines a second.
// Thread contract: thread-bound (one per logging thread and kind of message).
// With a `burst`, up to that many messages per interval pass (each client connecting is worth a
// line, a flood of them is not).
class Limiter {
 public:
  Limiter() = default;
  explicit Limiter(int64_t interval_ns, uint32_t burst = 1)
      : interval_ns_(interval_ns), burst_(burst < 1 ? 1 : burst) {}
  // True when a message may be logged now; `suppressed` gets the count held back since the last
  // message that passed.
  bool allow(int64_t now_ns, uint64_t& suppressed);
  // The same, with `suffix` set to " (N similar messages suppressed)" or "" for the line.
  bool allow(int64_t now_ns, std::string& suffix);
  // Messages held back since the limiter was made.
  uint64_t total_suppressed() const { return total_held_; }

 private:
  int64_t interval_ns_ = 5'000'000'000;
  uint32_t burst_ = 1;
  int64_t window_start_ns_ = INT64_MIN;  // the interval the passed messages are counted in
  uint32_t passed_in_window_ = 0;
  uint64_t held_ = 0;
  uint64_t total_held_ = 0;
};

}  // namespace log
}  // namespace ego3dpose
