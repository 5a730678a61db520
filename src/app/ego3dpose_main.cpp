// `ego3dpose`: one CLI for everything around the daemon (synth, train, eval, bench, ...).
#include <exception>
#include <iostream>

#include <CLI/CLI.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/heap.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
  (void)ego3dpose::keep_large_blocks();  // before libtorch allocates (core/heap.hpp)
  CLI::App app{"ego3dpose: egocentric 3D body pose from head-mounted stereo fisheye cameras"};
  app.set_version_flag("--version", std::string("ego3dpose ") + EGO3DPOSE_VERSION);
  app.require_subcommand(1);

  ego3dpose::app::add_rig_command(app);
  ego3dpose::app::add_preprocess_command(app);
  ego3dpose::app::add_config_command(app);
  ego3dpose::app::add_train_command(app);
  ego3dpose::app::add_bench_command(app);
  ego3dpose::app::add_bench_pipeline_command(app);
  ego3dpose::app::add_bench_smoothing_command(app);
  ego3dpose::app::add_bench_clients_command(app);
  ego3dpose::app::add_synth_command(app);
  ego3dpose::app::add_probe_command(app);
  ego3dpose::app::add_keypoints_command(app);
  ego3dpose::app::add_calibrate_command(app);
  ego3dpose::app::add_record_command(app);
  ego3dpose::app::add_eval_command(app);
  ego3dpose::app::add_plot_command(app);
  ego3dpose::app::add_soak_command(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const ego3dpose::ConfigError& e) {
    // A bad config, rig or calibration file: exit 2, as ego3dposed does.
    std::cerr << "ego3dpose: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "ego3dpose: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
