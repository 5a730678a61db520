// `ego3dposed --config FILE [overrides]`: the pose service (see daemon.hpp).
#include <CLI/CLI.hpp>

#include "daemon.hpp"

int main(int argc, char** argv) {
  ego3dpose::app::DaemonOptions o;
  CLI::App app{"ego3dposed: serves egocentric 3D body poses from stereo fisheye cameras"};
  app.set_version_flag("--version", std::string("ego3dposed ") + EGO3DPOSE_VERSION);
  app.add_option("-c,--config", o.config, "Config file")->capture_default_str();
  app.add_option(
      "--source", o.source,
      "Override capture.source (v4l2_pair, v4l2_sbs, replay_folder, replay_euroc, synthetic)");
  app.add_option("--replay", o.replay, "Override capture.replay.path");
  app.add_option("--rate", o.rate, "Replay / synthetic frame rate (Hz; 0 = as fast as possible)");
  app.add_option("--loop", o.loop, "Loop a replay (true/false)");
  app.add_option("--model", o.model, "Override model.checkpoint");
  app.add_option("--bind", o.bind, "Override publish.bind_address");
  app.add_option("--tcp-port", o.tcp_port, "Override publish.tcp_port (0 = any free port)");
  app.add_option("--json-port", o.json_port, "Override publish.json_port");
  app.add_option("--websocket-port", o.websocket_port, "Override publish.websocket_port");
  app.add_option("--log-level", o.log_level, "Override logging.level");
  auto* vmc = app.add_option("--vmc", o.vmc, "Send VMC to HOST:PORT (overrides the vmc section)");
  app.add_flag("--no-vmc", o.no_vmc, "Send no VMC")->excludes(vmc);
  app.add_option("--max-poses", o.max_poses, "Exit after this many poses (0 = never)");
  app.add_flag("!--keep-serving", o.exit_at_end,
               "Keep running (and sending status) after a replay ends");
  CLI11_PARSE(app, argc, argv);
  return ego3dpose::app::run_daemon(o);
}
