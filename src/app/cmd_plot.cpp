// `ego3dpose plot-loss --log RUN/loss_log.jsonl [--log ...] [--label NAME ...] --out PNG`: the
// training loss of one or more runs (stage 1 then stage 2 on one step axis, log scale), or one
// logged term (`--term mpjpe`) and one stage's steps alone (`--stage stage2`: runs whose stage 2
// started from another run's stage 1 line up). With `--validation`, the validation MPJPE the runs
// logged against their training time instead.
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
  std::string term = "total";
  std::string stage;  // empty: every stage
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
      if (!args.stage.empty() && stage != args.stage) continue;
      if (!j.contains(args.term) || !j[args.term].is_number()) continue;
      if (stage == "stage1") stage1_end = std::max(stage1_end, step);
      Series& s = by_stage[stage];
      s.label = args.stage.empty() ? name + " " + stage : name;
      s.x.push_back(step);
      s.y.push_back(j[args.term].get<double>());
    }
    if (by_stage.empty()) {
      throw std::runtime_error(path + ": no record has a '" +
                               (args.validation ? std::string("validation_mpjpe_mm") : args.term) +
                               "'" + (args.stage.empty() ? "" : " in stage '" + args.stage + "'"));
    }
    for (auto& [stage, s] : by_stage) {
      if (stage == "stage2" && args.stage.empty())
        for (double& x : s.x)
          x += stage1_end;  // one step axis: stage 2 follows stage 1
      series.push_back(std::move(s));
    }
  }
  ChartOptions options;
  options.title = args.validation ? "Validation MPJPE" : "Training loss";
  options.x_label = args.validation      ? "training time (minutes)"
                    : args.stage.empty() ? "optimiser step (stage 2 follows stage 1)"
                                         : "optimiser step of " + args.stage;
  options.y_label = args.validation        ? "MPJPE (mm)"
                    : args.term == "total" ? "total loss (log scale)"
                                           : args.term + " (log scale)";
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
  cmd->add_option("--term", args->term, "Logged term to plot (e.g. mpjpe)")->capture_default_str();
  cmd->add_option("--stage", args->stage,
                  "Only this stage's records, on its own step axis (e.g. stage2)");
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
