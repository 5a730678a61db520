#pragma once
// Each `ego3dpose` subcommand registers itself on the CLI11 app from its own file
// (cmd_<name>.cpp), so adding one touches only this list and its own file.

namespace CLI {
class App;
}

namespace ego3dpose::app {

void add_rig_command(CLI::App& app);
void add_preprocess_command(CLI::App& app);
void add_config_command(CLI::App& app);
void add_train_command(CLI::App& app);
void add_bench_command(CLI::App& app);
// Adds `bench pipeline` to the `bench` command: call after add_bench_command.
void add_bench_pipeline_command(CLI::App& app);
// Adds `bench smoothing` to the `bench` command: call after add_bench_command.
void add_bench_smoothing_command(CLI::App& app);
// Adds `bench clients` to the `bench` command: call after add_bench_command.
void add_bench_clients_command(CLI::App& app);
void add_record_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_plot_command(CLI::App& app);
void add_soak_command(CLI::App& app);
void add_synth_command(CLI::App& app);
void add_probe_command(CLI::App& app);
void add_keypoints_command(CLI::App& app);
void add_calibrate_command(CLI::App& app);

}  // namespace ego3dpose::app
