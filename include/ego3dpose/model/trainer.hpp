#pragma once
// Two-stage training of Ego3DPose (reference §7). Torch-free public header for the CLI.
//
// Stage 1 trains the heatmap networks (Net_J with L_JH, Net_P with L_PH, or the lite preset's
// shared network with both) with Adam; stage 2 freezes them and trains the autoencoder with
// D-Adaptation SGD on their predicted heatmaps. Both use the "lambda" schedule stepped per epoch
// by default: multiplier 1 − max(0, e − niter)/(niter_decay + 1) for epoch e =
// 1..niter+niter_decay; or a per-step cosine (StageSchedule). At the start of stage 2 the
// autoencoder's target standardisation (pose mean and std per coordinate) is set from the
// training poses, unless it resumes or starts from stage-2 weights (which keep their own).
//
// Samples are loaded by `loader_threads` background threads a few batches ahead of the step that
// needs them, in the same order as without them (the order depends only on seed, stage, epoch).
//
// EgoGlass (ModelConfig variant egoglass) trains in one stage instead, "end_to_end": every
// network at once on train.stage1's schedule with Adam, the pose loss reaching the heatmap
// networks; TrainSummary counts its steps as stage1_steps.
//
// Output folder: last.ckpt (weights + optimiser + progress, after every epoch: resume point),
// stage1.ckpt, stage2.ckpt and model.ckpt (the final network for PoseEstimator); with a
// validation source also best_stage1.ckpt (lowest validation heatmap MSE, the released stage-1
// key) and best.ckpt (lowest validation MPJPE of stage 2); loss_log.jsonl (one
// JSON object per logged step), config.json (the full config). All files written atomically
// except the append-only log.
//
// Thread contract: thread-bound; run() blocks. Sets libtorch's global thread count; while it
// runs, `loader_threads` threads call the sources' load() (which SampleSource allows).

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include <ego3dpose/core/distributed_env.hpp>
#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::model {

struct LossWeights;  // nn/losses.hpp

enum class LrSchedule {
  kLambda,  // "lambda": the reference's, per epoch (multiplier below)
  kCosine,  // "cosine": per step, linear warm-up, then half a cosine down to final_lr_fraction
};

struct StageSchedule {
  int niter = 5;          // epochs at the full rate
  int niter_decay = 5;    // epochs of linear decay
  int64_t max_steps = 0;  // > 0: stop the stage after this many optimiser steps
  double lr = 1e-3;
  LrSchedule schedule = LrSchedule::kLambda;
  // Cosine only: the first warmup_steps steps ramp linearly up to lr; the rate then falls to
  // final_lr_fraction·lr at the stage's last step (all niter + niter_decay epochs, or max_steps).
  int64_t warmup_steps = 0;
  double final_lr_fraction = 0.01;

  int epochs() const { return niter + niter_decay; }
  // The lambda schedule's multiplier for 1-based epoch e.
  double multiplier(int epoch) const;
  // The multiplier of the step after `done` completed steps of the stage's `total`, in 1-based
  // epoch e: multiplier(e) for lambda; the cosine's value for step `done` (0-based).
  double multiplier(int epoch, int64_t done, int64_t total) const;
};

std::string to_string(LrSchedule schedule);
// Throws std::invalid_argument naming the unknown value and the valid ones.
LrSchedule lr_schedule_from_string(std::string_view name);

struct TrainerConfig {
  ModelConfig model;
  std::string stages = "both";  // "stage1", "stage2" or "both"
  int batch_size = 16;
  uint64_t seed = 0;
  // "cpu", "cuda" (data-parallel: cuda:LOCAL_RANK, one GPU per local worker) or "cuda:N";
  // core/distributed_env.hpp training_device.
  std::string device = "cpu";
  int threads = 2;
  // Parameters and images in channels-last (NHWC) memory, oneDNN's fast layout on CPU: with
  // the thin, large maps of EgoGlass's body-part branch a training step is ~2.5x faster. Off by
  // default (the benchmark's runs were made without it; results differ in the last bits).
  bool channels_last = false;
  // Background threads that load the next batches' samples while a step runs (0: load them on
  // the training thread, between steps). They run no libtorch code.
  int loader_threads = 1;
  StageSchedule stage1{5, 5, 0, 1e-3};
  StageSchedule stage2{5, 10, 0, 1.0};
  // Stage 2 optimiser: "dadapt_sgd" (Ego3DPose) or "adam" (lr stage2.lr; the UnrealEgo repo).
  // Stage-1 auto-restart (reference §7): during the first `restart_horizon` steps, if any
  // heatmap loss term has not improved on its best for more than `restart_patience` steps, the
  // stage starts again from the initial weights with a new random decoder initialisation (the
  // "predict all zeros" collapse). After `max_restarts` restarts training just continues.
  bool auto_restart = true;
  int restart_horizon = 2000;
  int restart_patience = 300;
  int max_restarts = 5;
  std::string stage2_optimizer = "dadapt_sgd";
  double dadapt_growth_rate = 1.02;
  double dadapt_d0 = 1e-6;
  // The released code leaves the frozen heatmap networks in train mode during stage 2 (their
  // BatchNorm uses batch statistics and keeps updating running stats). Default: off (eval mode,
  // the clean choice); true replicates the quirk.
  bool stage2_heatmap_bn_train_mode = false;
  // A diagnostic, not a way to train a model for images: stage 2 (and the validation MPJPE)
  // reads the ground-truth heatmaps instead of stage 1's, so it measures how well the stage-2
  // network lifts perfect heatmaps to 3D (docs/results.md). Key: train.stage2.heatmaps,
  // "predicted" (default) or "ground_truth".
  bool stage2_ground_truth_heatmaps = false;
  // train.stage2.recalibrate_batchnorm: after stage 2, re-estimate the autoencoder's BatchNorm
  // running statistics at the final weights as the plain average over this many training
  // batches (evenly spaced samples, no step; "precise BatchNorm"), then validate again. The
  // exponential running averages trail the weights while the rate stays high, and eval mode then
  // normalises with an earlier network's statistics (docs/results.md, the SM gap). 0: off.
  int stage2_recalibrate_batchnorm = 0;
  int log_every = 10;               // steps between progress lines and log records
  bool resume = true;               // continue from <out>/last.ckpt when it exists
  int checkpoint_every_epochs = 1;  // last.ckpt after every N-th epoch (and the last one)
  // Optional: start from these weights (e.g. a stage-1 run). A checkpoint of another variant or
  // kind of stage 2 gives its heatmap networks only (they must match this model's).
  std::string init_checkpoint;
  std::string resnet_weights;  // optional: converted torchvision ResNet-18 file (checkpoint.hpp)
  std::shared_ptr<LossWeights> losses;  // null: the released scripts' weights
  // Data-parallel training (docs/training.md). This process's place among the workers comes
  // from the environment (`ego3dpose train` reads it: DistributedEnv::from_process_environment),
  // not from the config file. batch_size is the global batch: each of the world's workers
  // trains on its share of it (rank_share) and the gradients are averaged.
  DistributedEnv distributed;
  double distributed_timeout_s = 300.0;  // train.distributed_timeout_s: any collective's bound
  // train.distributed_backend: "auto" (NCCL on GPUs when libtorch has it, else Gloo), "gloo"
  // or "nccl" (core/distributed_env.hpp collective_backend).
  std::string distributed_backend = "auto";
  // train.batch_split: each worker's share of a step runs as this many micro-batches whose
  // gradients add up. One process with batch_split N takes the step N workers take, BatchNorm
  // included (its statistics are each micro-batch's, as they are each worker's share's).
  int batch_split = 1;

  // Sections: model, train (the keys above), losses (LossWeights). Errors name the key.
  void load(ConfigReader& reader);
  std::string to_json() const;
};

struct TrainSummary {
  int64_t stage1_steps = 0;
  int stage1_restarts = 0;
  int64_t stage2_steps = 0;
  double final_loss = 0.0;
  std::string model_path;  // <out>/model.ckpt
};

class Trainer {
 public:
  // `validation` may be null. Creates `out_dir`.
  Trainer(TrainerConfig config, const SampleSource& train, const SampleSource* validation,
          std::string out_dir);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  TrainSummary run();
  // Mean MPJPE in mm of the current network (eval mode) over `source`.
  double evaluate_mpjpe_mm(const SampleSource& source);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ego3dpose::model
