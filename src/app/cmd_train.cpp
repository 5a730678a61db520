// `ego3dpose train --config FILE --out DIR [--data DIR] [--set KEY=VALUE]...`: two-stage
// training (docs/model.md).
//
// The config has the trainer's sections (model, train, losses; see model/trainer.hpp) and a
// `data` section naming the training set:
//   kind: dataset   a dataset in the UnrealEgo layout (our synthetic renders or real UnrealEgo):
//                   root (folder), optional rig (camera models of the stored images)
//   kind: blobs     the procedural smoke-test set of model/blob_samples.hpp
// and optionally `stream` (synth_config, seed, first_sequence, samples_per_epoch): training
// frames rendered as training runs, never repeating (app/rendered_stream.hpp), in place of the
// dataset's training split; validation stays the dataset's.
// With train.stages: lifter the config trains the geometric lifter instead
// (config/train/lifter.yaml, app/lifter_data.hpp). Committed configs name no machine's folders:
// `--data DIR` sets data.root (and kind dataset);
// `--set` overrides any key after that.
//
// Data-parallel (docs/training.md): `--nproc N` starts N local workers of this same command
// (worker_launcher.hpp); a worker, or a process started by torchrun or srun, finds its place in
// the environment (core/distributed_env.hpp) and trains its share of every global batch.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/distributed_env.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/model/blob_samples.hpp>
#include <ego3dpose/model/trainer.hpp>

#include "app_config.hpp"
#include "commands.hpp"
#include "lifter_data.hpp"
#include "rendered_stream.hpp"
#include "synth_setup.hpp"
#include "worker_launcher.hpp"

namespace ego3dpose::app {

namespace {

struct TrainArgs {
  std::string config;
  std::string out;
  std::string data;              // --data: data.root, data.kind dataset
  std::string init;              // --init: train.init_checkpoint
  std::string device;            // --device: train.device
  std::vector<std::string> set;  // --set KEY=VALUE, after --data, --init and --device
  int nproc = 1;                 // --nproc: local data-parallel workers
};

// --nproc N: this command again in N workers, without --nproc.
void launch_local_workers(const TrainArgs& args) {
  if (DistributedEnv::from_process_environment().distributed()) {
    throw std::invalid_argument(
        "--nproc in a process that is already a data-parallel worker (RANK and WORLD_SIZE are "
        "set): use one or the other");
  }
  std::vector<std::string> worker_args{"train", "--config", args.config, "--out", args.out};
  if (!args.data.empty()) {
    worker_args.insert(worker_args.end(), {"--data", args.data});
  }
  if (!args.init.empty()) worker_args.insert(worker_args.end(), {"--init", args.init});
  if (!args.device.empty()) worker_args.insert(worker_args.end(), {"--device", args.device});
  for (const std::string& s : args.set)
    worker_args.insert(worker_args.end(), {"--set", s});
  const LaunchResult result = launch_workers(this_executable(), worker_args, args.nproc);
  if (result.code != 0) {
    throw std::runtime_error(
        fmt::format("train --nproc {}: a worker failed (exit status {}); "
                    "run the same command again to resume from {}/last.ckpt",
                    args.nproc, result.code, args.out));
  }
}

// How frames become samples for this model (the dataset's and the stream's alike).
data::SourceOptions sample_options(const model::ModelConfig& model) {
  data::SourceOptions options;
  options.preproc.output_size = model.image_size;
  options.pe_representation = model.pe_representation;
  options.subpixel_joint_targets = model.heatmap.subpixel_targets;
  return options;
}

std::unique_ptr<SampleSource> make_source(ConfigReader& data, const std::string& split,
                                          const model::ModelConfig& model) {
  const int image_size = model.image_size;
  std::string kind = "blobs";
  data.get("kind", kind);
  if (kind == "dataset") {
    std::string root;
    data.get("root", root);
    if (root.empty()) {
      data.fail("root", "is not set: pass the dataset folder with --data DIR");
    }
    data::SourceOptions options = sample_options(model);
    data.get("rig", options.rig_path);
    auto source = data::DatasetSource::open(root, split, options);
    if (source->size() == 0) return nullptr;
    return source;
  }
  if (kind != "blobs") {
    data.fail("kind", "unknown data source '" + kind + "' (use dataset or blobs)");
  }
  ConfigReader part = data.child(split);
  model::BlobSamplesConfig b;
  b.image_size = image_size;
  b.pe_representation = model.pe_representation;
  b.subpixel_joint_targets = model.heatmap.subpixel_targets;
  int64_t count = split == "train" ? 64 : 0;
  part.get("count", count);
  part.check(count >= 0, "count", "must not be negative");
  b.count = static_cast<size_t>(count);
  int64_t seed = split == "train" ? 1 : 2;
  part.get("seed", seed);
  part.check(seed >= 0, "seed", "must not be negative");
  b.seed = static_cast<uint64_t>(seed);
  part.get("joint_jitter_m", b.joint_jitter_m);
  if (b.count == 0) return nullptr;
  return std::make_unique<model::BlobSampleSource>(b);
}

// data.stream: training frames rendered as training runs. Refused when the dataset that
// validates has other cameras (the model would be chosen on images of another rig).
std::unique_ptr<SampleSource> make_stream(ConfigReader& data, const std::string& config_file,
                                          const model::ModelConfig& model) {
  ConfigReader st = data.child("stream");
  RenderedStreamOptions options;
  st.require("synth_config", options.synth_config);
  options.synth_config = resolve_config_path(config_file, options.synth_config);
  st.get("rig", options.rig);  // instead of the synth config's (a per-rig fine-tune)
  if (!options.rig.empty()) options.rig = resolve_config_path(config_file, options.rig);
  int64_t seed = 0;
  st.require("seed", seed);
  st.check(seed >= 0, "seed", "must not be negative");
  options.seed = static_cast<uint64_t>(seed);
  st.get("first_sequence", options.first_sequence);
  st.check(options.first_sequence >= 0, "first_sequence", "must not be negative");
  int64_t per_epoch = static_cast<int64_t>(options.samples_per_epoch);
  st.get("samples_per_epoch", per_epoch);
  st.check(per_epoch > 0, "samples_per_epoch", "must be positive");
  options.samples_per_epoch = static_cast<size_t>(per_epoch);
  st.get("hard_pose_weight", options.hard_pose_weight);
  st.check(options.hard_pose_weight >= 0.0, "hard_pose_weight", "must not be negative");
  options.pose_augmentation = read_pose_augmentation(st);
  auto stream = std::make_unique<RenderedStreamSource>(options, sample_options(model));

  std::string kind, root, rig_path;
  data.get("kind", kind);
  data.get("root", root);
  data.get("rig", rig_path);
  if (rig_path.empty() && kind == "dataset" && !root.empty()) rig_path = root + "/rig.yaml";
  if (!rig_path.empty() && std::filesystem::exists(rig_path)) {
    const StereoRig rig = load_rig(rig_path);
    constexpr int kGrid = 17;  // enough samples to see any lens or mount difference
    const model::LifterGeometry streamed =
        network_input_rays(stream->camera(0), stream->camera(1),
                           stream->generator().rig().T_left_from_right(), model.image_size, kGrid);
    const double difference =
        network_input_rays(*rig.left, *rig.right, rig.T_left_from_right(), model.image_size, kGrid)
            .max_ray_angle(streamed);
    if (difference > 1e-3) {
      st.fail(
          "synth_config",
          fmt::format("'{}' renders other cameras than {} (rays differ by up to {:.2f} degrees)",
                      options.synth_config, rig_path, difference * 180.0 / M_PI));
    }
    const double moved_m = (rig.T_left_from_right().translation() -
                            stream->generator().rig().T_left_from_right().translation())
                               .norm();
    if (moved_m > 1e-4) {
      st.fail("synth_config",
              fmt::format("'{}' puts the right camera {:.1f} mm from where {} has it",
                          options.synth_config, moved_m * 1000.0, rig_path));
    }
  }
  return stream;
}

void run_train(const TrainArgs& args) {
  if (args.nproc > 1) {
    launch_local_workers(args);
    return;
  }
  ConfigReader::Overrides overrides;
  if (!args.data.empty()) {
    overrides.emplace_back("data.kind", "dataset");
    overrides.emplace_back("data.root", yaml_string(args.data));
  }
  // A path given on the command line is relative to the working folder, not to the config.
  if (!args.init.empty()) {
    overrides.emplace_back("train.init_checkpoint",
                           yaml_string(std::filesystem::absolute(args.init).string()));
  }
  if (!args.device.empty()) overrides.emplace_back("train.device", yaml_string(args.device));
  for (auto& o : parse_set_options(args.set))
    overrides.push_back(std::move(o));
  ConfigReader root = ConfigReader::from_file(args.config, overrides);
  {
    // train.stages: lifter trains the geometric lifter on keypoints (lifter_data.hpp).
    std::string stages;
    ConfigReader t = root.child("train");
    t.get("stages", stages);
    if (stages == "lifter") {
      if (DistributedEnv::from_process_environment().distributed()) {
        t.fail("stages",
               "lifter trains in one process (minutes on one core): run it without "
               "--nproc, torchrun or srun");
      }
      run_lifter_training(root, args.config, args.out);
      return;
    }
  }
  model::TrainerConfig config;
  config.load(root);
  config.distributed = DistributedEnv::from_process_environment();
  const bool reports = config.distributed.is_rank0();  // the other workers stay quiet
  // As the lifter's stage does (lifter_data.cpp): weights named relative to the config file.
  config.init_checkpoint = resolve_config_path(args.config, config.init_checkpoint);
  config.resnet_weights = resolve_config_path(args.config, config.resnet_weights);
  ConfigReader data = root.child("data");
  std::unique_ptr<SampleSource> train = data.has("stream")
                                            ? make_stream(data, args.config, config.model)
                                            : make_source(data, "train", config.model);
  std::unique_ptr<SampleSource> validation = make_source(data, "validation", config.model);
  if (!train) root.fail("data", "names an empty training set");
  root.warn_unknown_keys();
  if (reports) std::cout << "config:\n" << config.to_json() << "\n";
  model::Trainer trainer(config, *train, validation.get(), args.out);
  const model::TrainSummary summary = trainer.run();
  const bool end_to_end = model::variant_parts(config.model.variant).end_to_end;
  if (reports && end_to_end) {
    std::cout << fmt::format("end to end: {} steps, final loss {:.5g}\n", summary.stage1_steps,
                             summary.final_loss);
  } else if (reports) {
    std::cout << fmt::format("stage 1: {} steps, stage 2: {} steps, final loss {:.5g}\n",
                             summary.stage1_steps, summary.stage2_steps, summary.final_loss);
  }
  // After stage 1 alone there is no trained pose path to score (and a lifter variant's stage 2
  // is not even built): the heatmap validation is in the log.
  if (validation && (summary.stage2_steps > 0 || end_to_end)) {
    const double mpjpe = trainer.evaluate_mpjpe_mm(*validation);  // every worker scores a share
    if (reports) std::cout << fmt::format("validation MPJPE {:.2f} mm\n", mpjpe);
  }
  if (reports) std::cout << "model: " << summary.model_path << "\n";
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("train", "Train the network (stage 1 heatmaps, stage 2 pose)");
  auto args = std::make_shared<TrainArgs>();
  cmd->add_option("--config", args->config, "Training config (YAML)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output folder (checkpoints, loss log)")->required();
  cmd->add_option("--data", args->data, "Training data set (sets data.root, data.kind dataset)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--init", args->init,
                  "Start from this checkpoint's weights (sets train.init_checkpoint): fine-tune "
                  "the shipped model for your rig, docs/own-headset.md")
      ->check(CLI::ExistingFile);
  cmd->add_option("--device", args->device,
                  "cpu, cuda or cuda:N (sets train.device); data-parallel, cuda gives each local "
                  "worker its own GPU (cuda:LOCAL_RANK)");
  add_set_option(*cmd, args->set);
  cmd->add_option("--nproc", args->nproc,
                  "Data-parallel: start this many local worker processes (train.batch_size is "
                  "the global batch, train.threads each worker's)")
      ->check(CLI::Range(1, 1024));
  cmd->callback([args] { run_train(*args); });
}

}  // namespace ego3dpose::app
