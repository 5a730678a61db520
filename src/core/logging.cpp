#include <mutex>

#include <fmt/format.h>
#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose {

void LoggingConfig::load(ConfigReader& reader) {
  reader.get("level", level);
  reader.get("modules", modules);
  for (const auto& [module, value] : modules) {
    if (spdlog::level::from_str(value) == spdlog::level::off && value != "off") {
      reader.fail("modules", "has an unknown level '" + value + "' for module '" + module +
                                 "' (use trace, debug, info, warn, error, critical or off)");
    }
  }
  if (spdlog::level::from_str(level) == spdlog::level::off && level != "off") {
    reader.fail("level", "is not a level: '" + level +
                             "' (use trace, debug, info, warn, error, critical or off)");
  }
}

YAML::Node LoggingConfig::to_yaml() const {
  YAML::Node node;
  node["level"] = level;
  for (const auto& [module, value] : modules)
    node["modules"][module] = value;
  return node;
}

namespace log {
namespace {

struct Registry {
  std::mutex mutex;
  LoggingConfig config;
};

Registry& registry() {
  static Registry r;
  return r;
}

spdlog::level::level_enum level_for(const LoggingConfig& config, const std::string& module) {
  auto it = config.modules.find(module);
  return spdlog::level::from_str(it != config.modules.end() ? it->second : config.level);
}

}  // namespace

std::shared_ptr<spdlog::logger> get(const std::string& module) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  if (auto existing = spdlog::get(module)) return existing;
  // Logs go to stderr, which journald captures under systemd; stdout stays for command output.
  auto logger = spdlog::stderr_color_mt(module);
  logger->set_level(level_for(r.config, module));
  // SPDLOG_LEVEL, when set, wins over the config for every module.
  spdlog::cfg::load_env_levels();
  return logger;
}

void configure(const LoggingConfig& config) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.config = config;
  spdlog::apply_all([&](const std::shared_ptr<spdlog::logger>& logger) {
    logger->set_level(level_for(config, logger->name()));
  });
  spdlog::cfg::load_env_levels();
}

bool Limiter::allow(int64_t now_ns, uint64_t& suppressed) {
  if (window_start_ns_ == INT64_MIN || now_ns - window_start_ns_ >= interval_ns_) {
    window_start_ns_ = now_ns;
    passed_in_window_ = 0;
  }
  if (passed_in_window_ >= burst_) {
    ++held_;
    ++total_held_;
    return false;
  }
  ++passed_in_window_;
  suppressed = held_;
  held_ = 0;
  return true;
}

bool Limiter::allow(int64_t now_ns, std::string& suffix) {
  uint64_t suppressed = 0;
  if (!allow(now_ns, suppressed)) return false;
  suffix =
      suppressed ? fmt::format(" ({} similar messages suppressed)", suppressed) : std::string();
  return true;
}

}  // namespace log
}  // namespace ego3dpose
