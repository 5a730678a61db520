// `ego3dpose rig show --rig FILE`: loads a rig, prints both cameras and what the network sees.
#include <cmath>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

#include "commands.hpp"

namespace ego3dpose::app {
namespace {

void print_camera(const char* side, const CameraModel& camera, const Eigen::Isometry3d& T,
                  const preproc::PreprocConfig& config, bool flip) {
  std::cout << side << ": " << camera.describe() << "\n";
  const Eigen::Vector3d t = T.translation();
  const Eigen::Vector3d axis = T.linear().col(2);
  std::cout << fmt::format(
      "  position in device frame ({:+.4f}, {:+.4f}, {:+.4f}) m, optical axis "
      "({:+.3f}, {:+.3f}, {:+.3f})\n",
      t.x(), t.y(), t.z(), axis.x(), axis.y(), axis.z());
  const auto plan = preproc::plan_egocap_crop(camera, config.output_size, flip);
  std::cout << fmt::format("  crop x [{}, {}) y [{}, {}) -> {}x{}{}\n", plan.crop.x,
                           plan.crop.x + plan.crop.width, plan.crop.y,
                           plan.crop.y + plan.crop.height, plan.output_size, plan.output_size,
                           flip ? ", mirrored" : "");
  const auto out = camera.transformed(plan.source_to_output, plan.output_size, plan.output_size);
  std::cout << "  network input: " << out->describe() << "\n";
}

}  // namespace

void add_rig_command(CLI::App& app) {
  auto* rig_cmd = app.add_subcommand("rig", "Inspect stereo rig calibration files");
  rig_cmd->require_subcommand(1);
  auto* show = rig_cmd->add_subcommand("show", "Print a rig's cameras and the preprocessing crop");
  auto path = std::make_shared<std::string>();
  show->add_option("--rig", *path, "Rig file (config/rigs/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  show->callback([path] {
    const StereoRig rig = load_rig(*path);
    const preproc::PreprocConfig config;
    std::cout << "rig '" << rig.name << "' from " << *path << "\n";
    std::cout << fmt::format("baseline {:.4f} m\n", rig.baseline_m());
    print_camera("left", *rig.left, rig.T_device_from_left, config, config.flip_left);
    print_camera("right", *rig.right, rig.T_device_from_right, config, config.flip_right);
  });
}

}  // namespace ego3dpose::app
