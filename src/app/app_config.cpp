#include "app_config.hpp"

#include <filesystem>

#include <ego3dpose/core/config_reader.hpp>

namespace ego3dpose::app {

YAML::Node AppConfig::to_yaml() const {
  YAML::Node node;
  node["logging"] = logging.to_yaml();
  node["rig"] = rig;
  node["preproc"] = preproc.to_yaml();
  return node;
}

AppConfig load_app_config(const std::string& path) {
  ConfigReader root = ConfigReader::from_file(path);
  AppConfig config;
  ConfigReader logging = root.child("logging");
  config.logging.load(logging);
  root.get("rig", config.rig);
  std::filesystem::path rig(config.rig);
  if (rig.is_relative()) {
    // Relative to the config file's folder's parent when the file sits in config/ (so
    // "config/rigs/x.yaml" works from the repository and from /etc/ego3dpose alike), else to
    // the config file's folder.
    const auto dir = std::filesystem::path(path).parent_path();
    const auto beside = dir / rig;
    const auto above = dir.parent_path() / rig;
    config.rig = (std::filesystem::exists(beside) || !std::filesystem::exists(above) ? beside : above)
                     .lexically_normal()
                     .string();
  }
  root.check(std::filesystem::exists(config.rig), "rig",
             "names a rig file that does not exist: " + config.rig);
  ConfigReader preproc = root.child("preproc");
  config.preproc.load(preproc);
  root.warn_unknown_keys();
  return config;
}

}  // namespace ego3dpose::app
