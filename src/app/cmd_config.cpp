// `ego3dpose config check --config FILE`: validates a config file and prints the effective
// config (every key, defaults included), as the daemon does at start-up.
#include <iostream>

#include <CLI/CLI.hpp>

#include <ego3dpose/core/rig.hpp>

#include "app_config.hpp"
#include "commands.hpp"
#include "sources.hpp"

namespace ego3dpose::app {

void add_config_command(CLI::App& app) {
  auto* config_cmd = app.add_subcommand("config", "Check config files");
  config_cmd->require_subcommand(1);
  auto* check =
      config_cmd->add_subcommand("check", "Validate a config and print its effective values");
  auto path = std::make_shared<std::string>("config/ego3dpose.yaml");
  check->add_option("--config", *path, "Config file")->capture_default_str();
  check->callback([path] {
    const AppConfig config = load_app_config(*path);
    const StereoRig rig = load_rig(config.rig);  // the rig must load too
    check_source_matches_rig(config, *path);
    YAML::Emitter out;
    out << config.to_yaml();
    std::cout << "# effective config of " << *path << "\n" << out.c_str() << "\n";
    std::cout << "# rig '" << rig.name << "': left " << rig.left->describe() << "; right "
              << rig.right->describe() << "\n";
  });
}

}  // namespace ego3dpose::app
