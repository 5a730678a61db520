// `ego3dpose keypoints --model FILE --data DIR --split S --out FILE`: stage 1's sub-pixel 2D
// joints and peak values for every frame of a dataset split, with the ground truth, in a
// keypoint file (core/keypoints.hpp): what the geometric lifter trains and is chosen on, cached
// once instead of running stage 1 in every lifter experiment.
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/model/lifter_trainer.hpp>

#include "commands.hpp"
#include "lifter_data.hpp"

namespace ego3dpose::app {

namespace {

struct KeypointsArgs {
  std::string model;
  std::string data;
  std::string split = "validation";
  std::string out;
  int threads = 2;
  int batch = 16;
  int every = 1;
};

void run_keypoints(const KeypointsArgs& args) {
  model::PoseEstimatorConfig ec;
  ec.checkpoint = args.model;
  ec.threads = args.threads;
  model::PoseEstimator estimator(ec);
  data::SourceOptions options;
  options.preproc.output_size = estimator.image_size();
  const auto source = data::DatasetSource::open(args.data, args.split, options);
  if (source->size() == 0) {
    throw std::runtime_error(args.data + ": the " + args.split + " split is empty");
  }
  const std::vector<KeypointSample> samples = compute_keypoints(estimator, *source, args.batch, args.every);
  const auto folder = std::filesystem::path(args.out).parent_path();
  if (!folder.empty()) std::filesystem::create_directories(folder);
  write_keypoint_file(args.out, samples, estimator.image_size());
  std::cout << fmt::format("{}: {} frames\n", args.out, samples.size());
  KeypointSet set(samples);
  const KeypointErrorModel errors = KeypointErrorModel::fit(set, estimator.image_size());
  std::cout << fmt::format("median 2D error: {:.2f} px visible, {:.2f} px occluded\n",
                           errors.median_error_px(JointViewState::kVisible),
                           errors.median_error_px(JointViewState::kOccluded));
  if (estimator.model_config().lifter.enabled) {
    std::cout << fmt::format("lifter MPJPE on these keypoints: {:.2f} mm\n",
                             model::lifter_mpjpe_mm(args.model, set, args.threads));
  }
}

}  // namespace

void add_keypoints_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "keypoints", "Cache stage 1's 2D joints of a dataset split (the geometric lifter's data)");
  auto args = std::make_shared<KeypointsArgs>();
  cmd->add_option("--model", args->model, "Checkpoint with trained joint heatmaps")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", args->data, "Dataset folder (UnrealEgo layout)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--split", args->split, "train, validation or test")
      ->check(CLI::IsMember({"train", "validation", "test"}));
  cmd->add_option("--out", args->out, "Keypoint file to write")->required();
  cmd->add_option("--threads", args->threads, "libtorch threads")->check(CLI::PositiveNumber);
  cmd->add_option("--batch", args->batch, "Pairs per forward pass")->check(CLI::PositiveNumber);
  cmd->add_option("--every", args->every, "Only every N-th frame of the split")
      ->check(CLI::PositiveNumber);
  cmd->callback([args] { run_keypoints(*args); });
}

}  // namespace ego3dpose::app
