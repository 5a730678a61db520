// `ego3dpose plot-loss --log RUN/loss_log.jsonl [--log ...] [--label NAME ...] --out PNG`: the
// training loss of one or more runs (stage 1 then stage 2 on one step axis, log scale). With
// `--validation`, the validation MPJPE the runs logged against their training time instead.
#include <algorithm>
#include <fstream>
#include <iostream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "chart.hpp"
#include "commands.hpp"

namespace ego3dpose::app {
namespace {

struct PlotLossArgs {
  std::vector<std::string> logs;
  std::vector<std::string> labels;
  std::string out;
  bool validation = false;
};

void run(const PlotLossArgs& args) {
  std::vector<Series> series;
  for (size_t k = 0; k < args.logs.size(); ++k) {
    const std::string& path = args.logs[k];
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    const std::string name = k < args.labels.size() ? args.labels[k] : path;
    std::map<std::string, Series> by_stage;
    double stage1_end = 0;
    int line_number = 0;
    for (std::string line; std::getline(in, line);) {
      ++line_number;
      if (line.empty()) continue;
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(line);
      } catch (const nlohmann::json::exception& e) {
        throw std::runtime_error(path + ":" + std::to_string(line_number) + ": " + e.what());
      }
      const std::string stage = j.value("stage", "");
      const double step = j.value("step", 0.0);
      if (args.validation) {
        if (!j.contains("validation_mpjpe_mm")) continue;
        Series& s = by_stage["validation"];
        s.label = name;
        s.x.push_back(j.value("elapsed_s", 0.0) / 60.0);
        s.y.push_back(j["validation_mpjpe_mm"].get<double>());
        continue;
      }
      if (stage == "stage1") stage1_end = std::max(stage1_end, step);
      Series& s = by_stage[stage];
      s.label = name + " " + stage;
      s.x.push_back(step);
      s.y.push_back(j.value("total", 0.0));
    }
    for (auto& [stage, s] : by_stage) {
      if (stage == "stage2")
        for (double& x : s.x)
          x += stage1_end;  // one step axis: stage 2 follows stage 1
      series.push_back(std::move(s));
    }
  }
  ChartOptions options;
  options.title = args.validation ? "Validation MPJPE" : "Training loss";
  options.x_label =
      args.validation ? "training time (minutes)" : "optimiser step (stage 2 follows stage 1)";
  options.y_label = args.validation ? "MPJPE (mm)" : "total loss (log scale)";
  options.log_y = !args.validation;
  write_line_chart(args.out, series, options);
  std::cout << "loss curves: " << args.out << "\n";
}

}  // namespace

void add_plot_command(CLI::App& app) {
  auto args = std::make_shared<PlotLossArgs>();
  auto* cmd = app.add_subcommand("plot-loss", "Draw the loss curves of training runs as a PNG");
  cmd->add_option("--log", args->logs, "loss_log.jsonl of a run (repeatable)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--label", args->labels, "Name of each run, in --log order");
  cmd->add_option("--out", args->out, "PNG to write")->required();
  cmd->add_flag("--validation", args->validation,
                "Plot the logged validation MPJPE against training time instead");
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
