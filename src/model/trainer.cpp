// GCC 12 reports -Wnull-dereference false positives inside inlined nlohmann::json and libtorch
// container code here (system headers, but the inlining point is this file).
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/enum_names.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/dadapt_sgd.hpp>
#include <ego3dpose/model/nn/losses.hpp>
#include <ego3dpose/model/nn/networks.hpp>
#include <ego3dpose/model/trainer.hpp>

#include "data_parallel.hpp"
#include "training_batches.hpp"

namespace ego3dpose::model {

namespace fs = std::filesystem;

double StageSchedule::multiplier(int epoch) const {
  return 1.0 - static_cast<double>(std::max(0, epoch - niter)) / (niter_decay + 1.0);
}

double StageSchedule::multiplier(int epoch, int64_t done, int64_t total) const {
  if (schedule == LrSchedule::kLambda) return multiplier(epoch);
  if (done < warmup_steps) return static_cast<double>(done + 1) / static_cast<double>(warmup_steps);
  // The last step (done = total − 1) runs at exactly final_lr_fraction.
  const double span = static_cast<double>(std::max<int64_t>(1, total - warmup_steps - 1));
  const double progress = std::clamp(static_cast<double>(done - warmup_steps) / span, 0.0, 1.0);
  const double pi = std::acos(-1.0);
  return final_lr_fraction + (1.0 - final_lr_fraction) * 0.5 * (1.0 + std::cos(pi * progress));
}

namespace {

constexpr EnumName<LrSchedule> kScheduleNames[] = {{LrSchedule::kLambda, "lambda"},
                                                   {LrSchedule::kCosine, "cosine"}};

}  // namespace

std::string to_string(LrSchedule schedule) {
  return enum_to_name(kScheduleNames, schedule);
}

LrSchedule lr_schedule_from_string(std::string_view name) {
  return enum_from_name(kScheduleNames, name, "learning-rate schedule");
}

namespace {

// The stage-2 target standardisation is measured on at most this many training poses, evenly
// spaced over the set: the mean and std of 16×3 coordinates settle well before, and reading more
// JSON files would only delay the first step.
constexpr size_t kPoseStatisticsSamples = 2000;
// A coordinate that does not vary over the poses measured (a tiny or degenerate training set)
// keeps this std: its output stays near the mean but is not multiplied by zero.
constexpr double kMinPoseStdM = 1e-3;
// Batches the prefetcher holds or builds ahead of the step, per loader thread: enough to cover a
// slow sample without holding many batches of 256-pixel images (~50 MB each at batch 16).
constexpr size_t kPrefetchBatchesPerThread = 2;

void load_schedule(ConfigReader& r, StageSchedule& s) {
  r.get("niter", s.niter);
  r.check(s.niter >= 0, "niter", "must not be negative");
  r.get("niter_decay", s.niter_decay);
  r.check(s.niter_decay >= 0, "niter_decay", "must not be negative");
  r.check(s.epochs() >= 1, "niter", "niter + niter_decay must be at least 1");
  r.get("max_steps", s.max_steps);
  r.check(s.max_steps >= 0, "max_steps", "must not be negative");
  r.get("lr", s.lr);
  r.check(s.lr > 0.0 && std::isfinite(s.lr), "lr", "must be a positive number");
  std::string schedule = to_string(s.schedule);
  r.get("schedule", schedule);
  try {
    s.schedule = lr_schedule_from_string(schedule);
  } catch (const std::invalid_argument& e) {
    r.fail("schedule", e.what());
  }
  r.get("warmup_steps", s.warmup_steps);
  r.check(s.warmup_steps >= 0, "warmup_steps", "must not be negative");
  r.get("final_lr_fraction", s.final_lr_fraction);
  r.check(s.final_lr_fraction >= 0.0 && s.final_lr_fraction <= 1.0, "final_lr_fraction",
          "must be from 0 to 1");
}

nlohmann::json schedule_json(const StageSchedule& s) {
  return {{"niter", s.niter},
          {"niter_decay", s.niter_decay},
          {"max_steps", s.max_steps},
          {"lr", s.lr},
          {"schedule", to_string(s.schedule)},
          {"warmup_steps", s.warmup_steps},
          {"final_lr_fraction", s.final_lr_fraction}};
}

std::string format_duration(double seconds) {
  const auto s = static_cast<int64_t>(std::max(0.0, seconds));
  return fmt::format("{:02d}:{:02d}:{:02d}", s / 3600, (s / 60) % 60, s % 60);
}

struct Batch {
  torch::Tensor left, right;    // (B, 3, S, S)
  torch::Tensor joint_gt;       // (B, 2·NH, H, W)
  torch::Tensor pe_gt;          // (B, 4·L, H, W)
  torch::Tensor pixel_lengths;  // (B, 2, L)
  torch::Tensor pose_cm;        // (B, J, 3) in network units
  torch::Tensor limb_rot;       // (B, L, 3)
  torch::Tensor body_parts;     // (B, 2·kBodyParts, P, P), EgoGlass only
};

// Consecutive batches of `batch_size` over 0..n−1, the last one short (evaluation order).
std::vector<std::vector<size_t>> sequential_batches(size_t n, size_t batch_size) {
  std::vector<std::vector<size_t>> batches;
  for (size_t first = 0; first < n; first += batch_size) {
    std::vector<size_t>& idx = batches.emplace_back();
    for (size_t i = first; i < std::min(n, first + batch_size); ++i)
      idx.push_back(i);
  }
  return batches;
}

}  // namespace

void TrainerConfig::load(ConfigReader& reader) {
  ConfigReader m = reader.child("model");
  model.load(m);
  ConfigReader t = reader.child("train");
  t.get("stages", stages);
  t.check(stages == "stage1" || stages == "stage2" || stages == "both", "stages",
          "must be stage1, stage2 or both");
  t.get("batch_size", batch_size);
  t.check(batch_size >= 1, "batch_size", "must be at least 1");
  int64_t seed_value = static_cast<int64_t>(seed);
  t.get("seed", seed_value);
  t.check(seed_value >= 0, "seed", "must not be negative");
  seed = static_cast<uint64_t>(seed_value);
  t.get("device", device);
  try {
    (void)torch::Device(device);
  } catch (const c10::Error&) {
    t.fail("device", "must be 'cpu', 'cuda' or 'cuda:N', got '" + device + "'");
  }
  t.get("threads", threads);
  t.check(threads >= 1, "threads", "must be at least 1");
  t.get("channels_last", channels_last);
  t.get("batch_split", batch_split);
  t.check(batch_split >= 1 && batch_size % batch_split == 0, "batch_split",
          "must be at least 1 and divide train.batch_size");
  t.get("distributed_timeout_s", distributed_timeout_s);
  t.check(distributed_timeout_s > 0.0, "distributed_timeout_s", "must be positive");
  t.get("distributed_backend", distributed_backend);
  t.check(distributed_backend == "auto" || distributed_backend == "gloo" ||
              distributed_backend == "nccl",
          "distributed_backend", "must be auto, gloo or nccl, got '" + distributed_backend + "'");
  t.get("loader_threads", loader_threads);
  t.check(loader_threads >= 0, "loader_threads", "must not be negative");
  t.get("log_every", log_every);
  t.check(log_every >= 1, "log_every", "must be at least 1");
  t.get("resume", resume);
  t.get("checkpoint_every_epochs", checkpoint_every_epochs);
  t.check(checkpoint_every_epochs >= 1, "checkpoint_every_epochs", "must be at least 1");
  t.get("init_checkpoint", init_checkpoint);
  t.get("resnet_weights", resnet_weights);
  ConfigReader s1 = t.child("stage1");
  load_schedule(s1, stage1);
  s1.get("auto_restart", auto_restart);
  s1.get("restart_horizon", restart_horizon);
  s1.check(restart_horizon >= 0, "restart_horizon", "must not be negative");
  s1.get("restart_patience", restart_patience);
  s1.check(restart_patience >= 1, "restart_patience", "must be at least 1");
  s1.get("max_restarts", max_restarts);
  s1.check(max_restarts >= 0, "max_restarts", "must not be negative");
  ConfigReader s2 = t.child("stage2");
  load_schedule(s2, stage2);
  s2.get("optimizer", stage2_optimizer);
  s2.check(stage2_optimizer == "dadapt_sgd" || stage2_optimizer == "adam", "optimizer",
           "must be dadapt_sgd or adam");
  s2.get("growth_rate", dadapt_growth_rate);
  s2.check(dadapt_growth_rate >= 1.0, "growth_rate", "must be at least 1");
  s2.get("d0", dadapt_d0);
  s2.check(dadapt_d0 > 0.0, "d0", "must be positive");
  s2.get("heatmap_bn_train_mode", stage2_heatmap_bn_train_mode);
  std::string heatmaps = stage2_ground_truth_heatmaps ? "ground_truth" : "predicted";
  s2.get("heatmaps", heatmaps);
  s2.check(heatmaps == "predicted" || heatmaps == "ground_truth", "heatmaps",
           "must be predicted or ground_truth");
  stage2_ground_truth_heatmaps = heatmaps == "ground_truth";
  s2.get("recalibrate_batchnorm", stage2_recalibrate_batchnorm);
  s2.check(stage2_recalibrate_batchnorm >= 0, "recalibrate_batchnorm", "must not be negative");
  losses = std::make_shared<LossWeights>();
  ConfigReader l = reader.child("losses");
  losses->load(l);
}

std::string TrainerConfig::to_json() const {
  const LossWeights w = losses ? *losses : LossWeights{};
  nlohmann::json j;
  j["model"] = nlohmann::json::parse(model.to_json());
  j["train"] = {{"stages", stages},
                {"batch_size", batch_size},
                {"seed", seed},
                {"device", device},
                {"threads", threads},
                {"channels_last", channels_last},
                {"batch_split", batch_split},
                {"distributed_timeout_s", distributed_timeout_s},
                {"distributed_backend", distributed_backend},
                {"loader_threads", loader_threads},
                {"log_every", log_every},
                {"resume", resume},
                {"checkpoint_every_epochs", checkpoint_every_epochs},
                {"init_checkpoint", init_checkpoint},
                {"resnet_weights", resnet_weights},
                {"stage1", schedule_json(stage1)},
                {"stage2", schedule_json(stage2)}};
  j["train"]["stage1"]["auto_restart"] = auto_restart;
  j["train"]["stage1"]["restart_horizon"] = restart_horizon;
  j["train"]["stage1"]["restart_patience"] = restart_patience;
  j["train"]["stage1"]["max_restarts"] = max_restarts;
  j["train"]["stage2"]["optimizer"] = stage2_optimizer;
  j["train"]["stage2"]["growth_rate"] = dadapt_growth_rate;
  j["train"]["stage2"]["d0"] = dadapt_d0;
  j["train"]["stage2"]["heatmap_bn_train_mode"] = stage2_heatmap_bn_train_mode;
  j["train"]["stage2"]["heatmaps"] = stage2_ground_truth_heatmaps ? "ground_truth" : "predicted";
  j["train"]["stage2"]["recalibrate_batchnorm"] = stage2_recalibrate_batchnorm;
  j["losses"] = {{"mpjpe", w.mpjpe},
                 {"cos_sim", w.cos_sim},
                 {"heatmap_rec", w.heatmap_rec},
                 {"rot_heatmap_rec", w.rot_heatmap_rec},
                 {"rot", w.rot},
                 {"heatmap", w.heatmap},
                 {"rot_heatmap", w.rot_heatmap},
                 {"heatmap_foreground", w.heatmap_foreground},
                 {"segmentation", w.segmentation}};
  return j.dump(2);
}

// The one stage of an end-to-end variant (EgoGlass), in checkpoints and logs.
constexpr const char* kEndToEndStage = "end_to_end";

// Thrown out of a stage-1 run when the auto-restart heuristic fires.
struct StageRestart {
  int64_t step = 0;
  std::string term;
};

struct Trainer::Impl {
  TrainerConfig config;
  const SampleSource& train;
  const SampleSource* validation;
  fs::path out_dir;
  LossWeights weights;
  VariantParts parts;
  std::vector<int> parents;
  torch::Device device{torch::kCPU};
  Ego3DPoseNet net{nullptr};
  std::unique_ptr<DataParallel> dp;  // set in a data-parallel run
  std::ofstream loss_log;
  std::shared_ptr<spdlog::logger> log = log::get("model");
  double best_mpjpe_mm = std::numeric_limits<double>::infinity();
  double best_heatmap_mse = std::numeric_limits<double>::infinity();
  bool watch_for_restart = false;  // set by run() for stage-1 attempts that may restart
  double last_loss = 0.0;
  std::string init_stage;  // the stage train.init_checkpoint was saved after, if any

  Impl(TrainerConfig c, const SampleSource& t, const SampleSource* v, std::string o)
      : config(std::move(c)), train(t), validation(v), out_dir(std::move(o)) {
    weights = config.losses ? *config.losses : LossWeights{};
    parts = variant_parts(config.model.variant);
    parents = config.model.skeleton().parents();
    device = torch::Device(worker_device(config));
  }

  // train.device for this worker: "cuda" is the local rank's GPU.
  static std::string worker_device(const TrainerConfig& c) {
    const int gpus =
        torch::cuda::is_available() ? static_cast<int>(torch::cuda::device_count()) : 0;
    try {
      return training_device(c.device, c.distributed, gpus);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("train.device: {}", e.what()));
    }
  }

  // The batch's tensors; they take over the gathered buffers (no copy on the CPU).
  Batch to_batch(HostBatch host) const {
    const ModelConfig& m = config.model;
    const auto b = static_cast<int64_t>(host.size);
    const int64_t s = m.image_size, h = m.heatmap_size(), nl = m.num_limbs();
    auto tensor = [this](std::vector<float>& values, std::vector<int64_t> shape) {
      auto owned = std::make_shared<std::vector<float>>(std::move(values));
      float* data = owned->data();
      // The deleter holds the buffer: it lives exactly as long as the tensor's storage.
      const auto release = [owned](void*) {};
      return torch::from_blob(data, shape, release, torch::kFloat).to(device);
    };
    Batch batch;
    batch.left = tensor(host.left, {b, 3, s, s});
    batch.right = tensor(host.right, {b, 3, s, s});
    if (config.channels_last) {
      batch.left = batch.left.contiguous(at::MemoryFormat::ChannelsLast);
      batch.right = batch.right.contiguous(at::MemoryFormat::ChannelsLast);
    }
    batch.joint_gt = tensor(host.joint_gt, {b, 2 * m.num_heatmaps(), h, h});
    batch.pe_gt = tensor(host.pe_gt, {b, 2 * m.num_pe_maps(), h, h});
    batch.pixel_lengths = tensor(host.pixel_lengths, {b, 2, nl});
    batch.pose_cm = tensor(host.pose, {b, m.num_joints(), 3});
    batch.limb_rot = tensor(host.limb_rot, {b, nl, 3});
    if (!host.body_part_masks.empty()) {
      const int64_t p = m.body_part_size();
      batch.body_parts = tensor(host.body_part_masks, {b, 2 * targets::kBodyParts, p, p});
    }
    return batch;
  }

  // `batches` of `source` in order, loaded ahead by train.loader_threads threads.
  BatchPrefetcher prefetch(const SampleSource& source,
                           std::vector<std::vector<size_t>> batches) const {
    const int threads = config.loader_threads;
    return BatchPrefetcher(
        std::move(batches),
        [this, &source](const std::vector<size_t>& idx) {
          return gather_batch(source, idx, config.model);
        },
        threads, kPrefetchBatchesPerThread * static_cast<size_t>(std::max(threads, 1)));
  }

  std::vector<torch::Tensor> heatmap_parameters() {
    std::vector<torch::Tensor> params;
    for (auto* m : net->heatmap_modules()) {
      for (auto& p : m->parameters())
        params.push_back(p);
    }
    return params;
  }

  LossTerms stage1_batch_loss(const Batch& b) {
    net->train();
    torch::Tensor joint, pe;
    net->heatmaps(b.left, b.right, joint, pe);
    LossTerms all;
    all.total = torch::zeros({}, b.left.options());
    auto add = [&](const LossTerms& t) {
      all.terms.insert(all.terms.end(), t.terms.begin(), t.terms.end());
      all.total = all.total + t.total;
    };
    if (joint.defined()) add(joint_heatmap_loss(joint, b.joint_gt, weights));
    if (pe.defined()) add(pe_heatmap_loss(pe, b.pe_gt, b.pixel_lengths, weights));
    return all;
  }

  Stage2Terms stage2_terms() const {
    Stage2Terms t;
    t.joint_reconstruction = parts.heatmap_encoder;
    t.pe_reconstruction = parts.heatmap_encoder && parts.encoder_sees_pe;
    t.limb_orientation = parts.stereo_matcher || parts.orientation_decoder;
    return t;
  }

  // Stage 2's input: stage 1's maps, or the targets for the ground-truth diagnostic.
  void stage2_heatmaps(const Batch& b, torch::Tensor& joint, torch::Tensor& pe) {
    if (config.stage2_ground_truth_heatmaps) {
      joint = parts.joint_heatmaps ? b.joint_gt : torch::Tensor();
      pe = parts.pe_heatmaps ? b.pe_gt : torch::Tensor();
      return;
    }
    torch::NoGradGuard no_grad;
    net->heatmaps(b.left, b.right, joint, pe);
  }

  // Stage 2's loss on given heatmaps; the reconstruction targets are detached (stage2_loss).
  LossTerms stage2_forward(const Batch& b, AutoencoderOutput& out) {
    torch::Tensor joint, pe;
    stage2_heatmaps(b, joint, pe);
    return stage2_loss_on(b, joint, pe, out);
  }

  LossTerms stage2_loss_on(const Batch& b, const torch::Tensor& joint, const torch::Tensor& pe,
                           AutoencoderOutput& out) {
    out = net->autoencoder->forward(joint, pe, parts.heatmap_encoder);
    Stage2LossInputs in;
    in.pose_pred = out.pose;
    in.pose_gt = b.pose_cm;
    in.pixel_lengths = b.pixel_lengths;
    in.limb_rot_pred = out.limb_rot;
    in.limb_rot_gt = b.limb_rot;
    if (parts.heatmap_encoder) {
      const int64_t nj = 2 * config.model.num_heatmaps();
      in.joint_heatmaps = joint;
      in.joint_reconstruction = out.reconstruction.slice(1, 0, nj);
      if (parts.encoder_sees_pe) {
        in.pe_heatmaps = pe;
        in.pe_reconstruction = out.reconstruction.slice(1, nj, out.reconstruction.size(1));
      }
    }
    return stage2_loss(in, parents, stage2_terms(), weights);
  }

  void set_stage2_modes() {
    net->train();
    // Without the quirk the frozen networks run in eval mode (running statistics, no updates).
    if (!config.stage2_heatmap_bn_train_mode) {
      for (auto* m : net->heatmap_modules())
        m->eval();
    }
  }

  LossTerms stage2_batch_loss(const Batch& b) {
    set_stage2_modes();
    AutoencoderOutput out;
    return stage2_forward(b, out);
  }

  // EgoGlass (reference §6, §7): one stage for every network. L_JH and the body-part masks'
  // MSE per view, plus the baseline's stage-2 terms on the predicted maps, which the pose loss
  // reaches (they are not detached; the reconstruction targets are).
  LossTerms end_to_end_batch_loss(const Batch& b) {
    net->train();
    torch::Tensor joint, body_parts;
    net->heatmaps_and_body_parts(b.left, b.right, joint, body_parts);
    LossTerms all = joint_heatmap_loss(joint, b.joint_gt, weights);
    AutoencoderOutput out;
    for (const LossTerms& t : {body_part_loss(body_parts, b.body_parts, weights),
                               stage2_loss_on(b, joint, torch::Tensor(), out)}) {
      all.terms.insert(all.terms.end(), t.terms.begin(), t.terms.end());
      all.total = all.total + t.total;
    }
    return all;
  }

  using LossFn = std::function<LossTerms(const Batch&)>;

  // One optimiser step on this worker's share of a global batch: the gradients of its
  // batch_split micro-batches add up, then (data-parallel) are averaged over the workers.
  // Returns the loss terms' mean over the micro-batches and the workers, detached, so that
  // every worker logs, checks and decides (auto-restart, a non-finite loss) on the same figures.
  LossTerms optimiser_step(torch::optim::Optimizer& opt, BatchPrefetcher& batches,
                           const LossFn& loss, GradientAverager* averager) {
    opt.zero_grad();
    std::vector<torch::Tensor> sums;  // total, then each term
    LossTerms mean;
    for (int m = 0; m < config.batch_split; ++m) {
      const Batch b = to_batch(batches.next());
      const LossTerms terms = loss(b);
      if (averager != nullptr) averager->begin_backward(m + 1 == config.batch_split);
      (terms.total / config.batch_split).backward();
      if (m == 0) {
        mean.terms = terms.terms;
        sums.push_back(terms.total.detach().clone());
        for (const auto& t : terms.terms)
          sums.push_back(t.value.detach().clone());
      } else {
        sums[0] += terms.total.detach();
        for (size_t i = 0; i < terms.terms.size(); ++i)
          sums[i + 1] += terms.terms[i].value.detach();
      }
    }
    if (averager != nullptr) averager->finish();
    opt.step();
    torch::Tensor packed = torch::stack(sums).to(torch::kCPU) / config.batch_split;
    if (dp) dp->average({packed});
    mean.total = packed[0];
    for (size_t i = 0; i < mean.terms.size(); ++i)
      mean.terms[i].value = packed[static_cast<int64_t>(i) + 1];
    return mean;
  }

  // Rank 0's BatchNorm running statistics (and other buffers) in every replica: training
  // updates each worker's from its own share, so they drift apart; evaluation and the saved
  // model use rank 0's.
  void share_buffers() {
    if (dp) dp->broadcast(net->buffers());
  }

  void write_log(const std::string& stage, int epoch, int64_t step, double lr, double rate,
                 const LossTerms& terms) {
    if (!writes_files()) return;
    nlohmann::json j;
    j["stage"] = stage;
    j["epoch"] = epoch;
    j["step"] = step;
    j["lr"] = lr;
    j["samples_per_s"] = rate;
    j["total"] = terms.total.item<double>();
    for (const auto& t : terms.terms)
      j[t.name] = t.value.item<double>();
    loss_log << j.dump() << "\n";
    loss_log.flush();
  }

  // Rank 0 writes every file of a data-parallel run; the other workers' replicas are the same.
  bool writes_files() const { return !dp || dp->rank() == 0; }

  void save_progress(const std::string& path, const std::string& stage, int epoch, int64_t step,
                     bool complete, const torch::optim::Optimizer* opt) {
    if (!writes_files()) return;
    CheckpointInfo info;
    info.model = config.model;
    info.stage = stage;
    info.epoch = epoch;
    info.step = step;
    info.training_config = config.to_json();
    std::map<std::string, std::string> sections{{"model", serialize_module(*net)}};
    if (opt != nullptr) sections["optimizer"] = serialize_optimizer(*opt);
    nlohmann::json progress = {
        {"stage", stage}, {"epoch", epoch}, {"step", step}, {"complete", complete}};
    if (std::isfinite(best_mpjpe_mm)) progress["best_mpjpe_mm"] = best_mpjpe_mm;
    sections["trainer"] = progress.dump();
    write_checkpoint(path, info, sections);
  }

  // Runs epochs start_epoch+1..epochs of one stage. Returns the steps done in the stage.
  int64_t run_stage(const std::string& stage, const StageSchedule& schedule,
                    torch::optim::Optimizer& opt, int start_epoch, int64_t start_step,
                    const LossFn& loss) {
    const size_t n = train.epoch_size();
    // A stream's epochs take successive blocks of its indices; a fixed set reshuffles all of it.
    const bool streaming = n < train.size();
    const auto batch_size = static_cast<size_t>(config.batch_size);
    if (n < batch_size) {
      throw std::invalid_argument(fmt::format(
          "training set has {} samples, fewer than train.batch_size {}", n, batch_size));
    }
    const int64_t steps_per_epoch = static_cast<int64_t>(n / batch_size);  // drop_last
    const int world = dp ? dp->world_size() : 1;
    const int rank = dp ? dp->rank() : 0;
    const auto micro_batches = static_cast<size_t>(world * config.batch_split);
    if (batch_size % micro_batches != 0) {
      throw std::invalid_argument(fmt::format(
          "train.batch_size {} does not split into {} worker(s) x train.batch_split {}: make it "
          "a multiple of {}",
          batch_size, world, config.batch_split, micro_batches));
    }
    const size_t micro_batch = batch_size / micro_batches;
    std::unique_ptr<GradientAverager> averager;
    if (dp) {
      std::vector<torch::Tensor> trained;
      for (auto& group : opt.param_groups()) {
        for (auto& p : group.params())
          trained.push_back(p);
      }
      averager = std::make_unique<GradientAverager>(*dp, std::move(trained));
    }
    int64_t total = steps_per_epoch * schedule.epochs();
    if (schedule.max_steps > 0) total = std::min(total, schedule.max_steps);
    int64_t step = start_step;
    const auto t0 = std::chrono::steady_clock::now();
    int64_t steps_this_run = 0;
    std::map<std::string, std::pair<double, int64_t>> best_terms;  // auto-restart: best, step
    for (int epoch = start_epoch + 1; epoch <= schedule.epochs() && step < total; ++epoch) {
      // The order depends only on (seed, stage, epoch), so a resumed run sees the same batches.
      std::vector<size_t> order(n);
      std::iota(order.begin(), order.end(), size_t{0});
      // An end-to-end run sees stage 1's order.
      std::mt19937_64 rng(config.seed * 1000003ULL + (stage == "stage2" ? 500U : 0U) +
                          static_cast<uint64_t>(epoch));
      std::shuffle(order.begin(), order.end(), rng);
      if (streaming) {
        const size_t block = static_cast<size_t>(epoch - 1) * n;
        if (block + n > train.size()) {
          throw std::invalid_argument(
              fmt::format("{} epoch {}: the training stream holds {} samples, fewer than {} "
                          "epochs of {}",
                          stage, epoch, train.size(), epoch, n));
        }
        for (size_t& index : order)
          index += block;
      }
      const int64_t steps_this_epoch = std::min(steps_per_epoch, total - step);
      // This worker's micro-batches, step by step: its share of each global batch, split.
      std::vector<std::vector<size_t>> epoch_batches;
      for (int64_t s = 0; s < steps_this_epoch; ++s) {
        const auto first = order.begin() + static_cast<std::ptrdiff_t>(s * config.batch_size);
        const std::vector<size_t> share =
            rank_share(std::vector<size_t>(first, first + static_cast<std::ptrdiff_t>(batch_size)),
                       rank, world);
        for (size_t m = 0; m < share.size(); m += micro_batch) {
          const auto part = share.begin() + static_cast<std::ptrdiff_t>(m);
          epoch_batches.emplace_back(part, part + static_cast<std::ptrdiff_t>(micro_batch));
        }
      }
      BatchPrefetcher batches = prefetch(train, std::move(epoch_batches));
      for (int64_t s = 0; s < steps_this_epoch; ++s) {
        // Set every step: the cosine schedule changes per step, the lambda one per epoch.
        const double lr = schedule.lr * schedule.multiplier(epoch, step, total);
        for (auto& group : opt.param_groups())
          group.options().set_lr(lr);
        const LossTerms terms = optimiser_step(opt, batches, loss, averager.get());
        ++step;
        ++steps_this_run;
        last_loss = terms.total.item<double>();
        if (watch_for_restart && step <= config.restart_horizon) {
          for (const auto& t : terms.terms) {
            const bool heatmap_term =
                t.name.rfind("heatmap_", 0) == 0 || t.name.rfind("limb_heatmap_", 0) == 0;
            if (!heatmap_term || t.name.find("_rec") != std::string::npos) continue;
            const double v = t.value.item<double>();
            auto it = best_terms.find(t.name);
            if (it == best_terms.end() || v < it->second.first) {
              best_terms[t.name] = {v, step};
            } else if (step - it->second.second > config.restart_patience) {
              throw StageRestart{step, t.name};
            }
          }
        }
        if (!std::isfinite(last_loss)) {
          throw std::runtime_error(
              fmt::format("{} epoch {} step {}: loss is {}", stage, epoch, step, last_loss));
        }
        if (step % config.log_every == 0 || step == total || s + 1 == steps_per_epoch) {
          const double elapsed =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          const double steps_per_s = static_cast<double>(steps_this_run) / std::max(elapsed, 1e-9);
          const double rate = steps_per_s * static_cast<double>(batch_size);
          std::string line = fmt::format(
              "{} epoch {}/{} step {}/{} {:.1f} samples/s ETA {} lr {:.3g} loss {:.5g}", stage,
              epoch, schedule.epochs(), step, total, rate,
              format_duration(static_cast<double>(total - step) / steps_per_s), lr, last_loss);
          for (const auto& t : terms.terms) {
            line += fmt::format(" {} {:.4g}", t.name, t.value.item<double>());
          }
          if (averager) {
            // The gradient all-reduce's time after backward: what data parallelism costs.
            line += fmt::format(" allreduce_wait {:.1f}%",
                                100.0 * averager->waited_seconds() / std::max(elapsed, 1e-9));
          }
          log->info("{}", line);
          write_log(stage, epoch, step, lr, rate, terms);
        }
      }
      const bool complete = epoch == schedule.epochs() || step >= total;
      share_buffers();
      if (stage == "stage1" && validation != nullptr && validation->size() > 0) {
        // The released selection key: per-sample mean of MSE_L + MSE_R (normalised for Net_P).
        const double mse = evaluate_heatmaps(*validation);
        log->info("{} epoch {}: validation mse_heatmap {:.6g}", stage, epoch, mse);
        if (mse < best_heatmap_mse) {
          best_heatmap_mse = mse;
          save_progress((out_dir / "best_stage1.ckpt").string(), stage, epoch, step, complete,
                        nullptr);
        }
      }
      if (stage != "stage1" && validation != nullptr && validation->size() > 0) {
        const double mpjpe = evaluate(*validation);
        log->info("{} epoch {}: validation MPJPE {:.2f} mm", stage, epoch, mpjpe);
        if (mpjpe < best_mpjpe_mm) {
          best_mpjpe_mm = mpjpe;
          save_progress((out_dir / "best.ckpt").string(), stage, epoch, step, complete, nullptr);
        }
      }
      if (complete || epoch % config.checkpoint_every_epochs == 0) {
        save_progress((out_dir / "last.ckpt").string(), stage, epoch, step, complete, &opt);
      }
    }
    return step;
  }

  // The evaluation batches over 0..n-1 this worker scores: every world_size-th of them (all of
  // them in one process); the workers' sums add up to the whole set's.
  std::vector<std::vector<size_t>> evaluation_batches(size_t n) const {
    auto all = sequential_batches(n, static_cast<size_t>(config.batch_size));
    if (!dp) return all;
    std::vector<std::vector<size_t>> mine;
    for (size_t k = static_cast<size_t>(dp->rank()); k < all.size();
         k += static_cast<size_t>(dp->world_size()))
      mine.push_back(std::move(all[k]));
    return mine;
  }

  double evaluate_heatmaps(const SampleSource& source) {
    net->eval();
    torch::NoGradGuard no_grad;
    LossWeights unit;  // weights 1: the plain MSE sums
    double sum = 0.0;
    const size_t n = source.size();
    BatchPrefetcher batches = prefetch(source, evaluation_batches(n));
    for (size_t k = 0; k < batches.size(); ++k) {
      const Batch b = to_batch(batches.next());
      torch::Tensor joint, pe;
      net->heatmaps(b.left, b.right, joint, pe);
      double batch_loss = 0.0;
      if (joint.defined())
        batch_loss += joint_heatmap_loss(joint, b.joint_gt, unit).total.item<double>();
      if (pe.defined()) {
        batch_loss += pe_heatmap_loss(pe, b.pe_gt, b.pixel_lengths, unit).total.item<double>();
      }
      sum += batch_loss * static_cast<double>(b.left.size(0));
    }
    if (dp) sum = dp->sum(sum);
    return n == 0 ? 0.0 : sum / static_cast<double>(n);
  }

  double evaluate(const SampleSource& source) {
    net->eval();
    torch::NoGradGuard no_grad;
    double sum = 0.0;
    const size_t n = source.size();
    BatchPrefetcher batches = prefetch(source, evaluation_batches(n));
    for (size_t k = 0; k < batches.size(); ++k) {
      const Batch b = to_batch(batches.next());
      torch::Tensor joint, pe;
      stage2_heatmaps(b, joint, pe);
      const torch::Tensor pose = net->autoencoder->forward(joint, pe, false).pose;
      // Per-sample MPJPE in network units, then mm.
      torch::Tensor err = (pose - b.pose_cm).norm(2, 2).mean(1);
      sum += err.sum().item<double>() * config.model.normalisation.pose_unit_m * 1000.0;
    }
    if (dp) sum = dp->sum(sum);
    return n == 0 ? 0.0 : sum / static_cast<double>(n);
  }

  // Precise BatchNorm for stage 2 (TrainerConfig::stage2_recalibrate_batchnorm): every
  // BatchNorm of the autoencoder forgets its running statistics and averages those of `batches`
  // training batches (cumulative, momentum none) at the current weights, under no_grad; the
  // frozen heatmap networks keep theirs. Each worker measures its own batches; rank 0's are kept.
  void recalibrate_stage2_batchnorm(int batches) {
    std::vector<torch::nn::BatchNormOptions*> options;
    for (const auto& m : net->autoencoder->modules(/*include_self=*/false)) {
      if (auto* bn = m->as<torch::nn::BatchNorm1d>()) {
        bn->reset_running_stats();
        options.push_back(&bn->options);
      } else if (auto* bn2 = m->as<torch::nn::BatchNorm2d>()) {
        bn2->reset_running_stats();
        options.push_back(&bn2->options);
      }
    }
    std::vector<c10::optional<double>> momentum;
    for (auto* o : options) {
      momentum.push_back(o->momentum());
      o->momentum(c10::nullopt);
    }
    // Batches of the size training normalised over (a worker's micro-batch), spread evenly
    // over the training set.
    const int world = dp ? dp->world_size() : 1;
    const auto size = static_cast<size_t>(config.batch_size / (world * config.batch_split));
    const size_t n = train.epoch_size();
    const size_t count = std::min(n, static_cast<size_t>(batches) * size);
    std::vector<size_t> picked;
    for (size_t k = 0; k < count; ++k)
      picked.push_back(k * n / count);
    std::vector<std::vector<size_t>> groups;
    for (size_t first = 0; first + size <= picked.size(); first += size)
      groups.emplace_back(picked.begin() + static_cast<std::ptrdiff_t>(first),
                          picked.begin() + static_cast<std::ptrdiff_t>(first + size));
    set_stage2_modes();
    {
      torch::NoGradGuard no_grad;
      BatchPrefetcher prefetched = prefetch(train, groups);
      for (size_t k = 0; k < prefetched.size(); ++k) {
        const Batch b = to_batch(prefetched.next());
        torch::Tensor joint, pe;
        stage2_heatmaps(b, joint, pe);
        (void)net->autoencoder->forward(joint, pe, parts.heatmap_encoder);
      }
    }
    for (size_t i = 0; i < options.size(); ++i)
      options[i]->momentum(momentum[i]);
    share_buffers();
    log->info("stage 2 BatchNorm statistics re-estimated on {} training batches of {}",
              groups.size(), size);
    if (validation != nullptr && validation->size() > 0) {
      const double mpjpe = evaluate(*validation);
      log->info("stage2: validation MPJPE {:.2f} mm after the BatchNorm re-estimate", mpjpe);
    }
  }

  // The autoencoder's target standardisation from evenly spaced training poses (network units).
  void standardise_stage2_targets() {
    const size_t n = train.epoch_size();  // a stream's first epoch
    const size_t count = std::min(n, kPoseStatisticsSamples);
    if (count == 0) return;  // run_stage refuses an empty training set with its own message
    const double unit = config.model.normalisation.pose_unit_m;
    const auto values = static_cast<size_t>(3 * config.model.num_joints());
    std::vector<double> sum(values, 0.0), sum_sq(values, 0.0);
    for (size_t k = 0; k < count; ++k) {
      const size_t index = k * n / count;
      const std::vector<float> pose = train.pose_local_m(index);
      if (pose.size() != values) {
        throw std::invalid_argument(
            fmt::format("training sample {}: pose_local_m has {} values, the model expects {}",
                        index, pose.size(), values));
      }
      for (size_t i = 0; i < values; ++i) {
        const double v = static_cast<double>(pose[i]) / unit;
        sum[i] += v;
        sum_sq[i] += v * v;
      }
    }
    std::vector<float> mean(values), std(values);
    double mean_std_m = 0.0;
    for (size_t i = 0; i < values; ++i) {
      const double m = sum[i] / static_cast<double>(count);
      const double var = std::max(0.0, sum_sq[i] / static_cast<double>(count) - m * m);
      mean[i] = static_cast<float>(m);
      std[i] = static_cast<float>(std::max(std::sqrt(var), kMinPoseStdM / unit));
      mean_std_m += static_cast<double>(std[i]) * unit / static_cast<double>(values);
    }
    const int64_t nj = config.model.num_joints();
    net->autoencoder->set_pose_statistics(
        torch::from_blob(mean.data(), {nj, 3}, torch::kFloat).to(device),
        torch::from_blob(std.data(), {nj, 3}, torch::kFloat).to(device));
    log->info(
        "stage 2 targets standardised with the mean and std of {} training poses (mean std "
        "{:.1f} mm)",
        count, 1000.0 * mean_std_m);
  }

  void build_network() {
    torch::manual_seed(config.seed);
    net = Ego3DPoseNet(config.model);
    if (!config.resnet_weights.empty()) {
      for (auto* m : net->heatmap_modules()) {
        ResNet18Encoder* encoder = nullptr;
        if (auto* hm = dynamic_cast<HeatmapNetImpl*>(m)) encoder = &hm->encoder;
        if (auto* eg = dynamic_cast<EgoGlassNetImpl*>(m)) encoder = &eg->encoder;
        if (encoder == nullptr) continue;
        const int n = load_torchvision_resnet18(*encoder, config.resnet_weights);
        log->info("loaded {} ResNet-18 tensors from '{}'", n, config.resnet_weights);
      }
    }
    if (!config.init_checkpoint.empty()) {
      CheckpointFile file = read_checkpoint(config.init_checkpoint);
      auto it = file.sections.find("model");
      if (it == file.sections.end()) {
        throw CheckpointError(config.init_checkpoint + ": checkpoint has no model weights");
      }
      const ModelConfig& base = file.info.model;
      if (base.lifter.enabled != config.model.lifter.enabled ||
          base.variant != config.model.variant) {
        // Another stage 2 (a geometric lifter model for the paper's autoencoder, or another
        // variant's autoencoder on the same stage 1): only the heatmap networks carry over, as
        // if it had been saved after stage 1. This stage 2 keeps its own seeded initialisation.
        copy_heatmap_networks(net, config.init_checkpoint);
        init_stage = "stage1";
        log->info(
            "initialised stage 1 from '{}' ({} model of variant {}: its stage 2 is not "
            "this one's)",
            config.init_checkpoint, base.lifter.enabled ? "a geometric lifter" : "an autoencoder",
            to_string(base.variant));
      } else {
        deserialize_module(*net, it->second, config.init_checkpoint);
        init_stage = file.info.stage;
        log->info("initialised from '{}' ({} epoch {})", config.init_checkpoint, file.info.stage,
                  file.info.epoch);
      }
    }
    net->to(device);
    if (config.channels_last) to_channels_last(*net);
  }

  TrainSummary run() {
    torch::set_num_threads(config.threads);
    if (config.distributed.distributed()) {
      std::string backend;
      try {
        backend = collective_backend(config.distributed_backend, device.is_cuda(), kHaveNcclGroup);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(fmt::format("train.distributed_backend: {}", e.what()));
      }
      // One worker reports; the others speak only of trouble.
      if (!config.distributed.is_rank0()) log->set_level(spdlog::level::warn);
      dp = std::make_unique<DataParallel>(
          config.distributed,
          std::chrono::milliseconds(static_cast<int64_t>(config.distributed_timeout_s * 1000.0)),
          device, backend == "nccl" ? DataParallel::Backend::kNccl : DataParallel::Backend::kGloo);
    }
    fs::create_directories(out_dir);
    build_network();
    if (writes_files())
      write_file_atomically((out_dir / "config.json").string(), config.to_json() + "\n");

    // Resume state.
    std::string resumed_stage;
    int resumed_epoch = 0;
    int64_t resumed_step = 0;
    bool resumed_complete = false;
    std::string optimizer_state;
    const fs::path last = out_dir / "last.ckpt";
    if (config.resume && fs::exists(last)) {
      CheckpointFile file = read_checkpoint(last.string());
      deserialize_module(*net, file.sections.at("model"), last.string());
      const auto progress = nlohmann::json::parse(file.sections.at("trainer"));
      resumed_stage = progress.at("stage").get<std::string>();
      resumed_epoch = progress.at("epoch").get<int>();
      resumed_step = progress.at("step").get<int64_t>();
      resumed_complete = progress.at("complete").get<bool>();
      best_mpjpe_mm = progress.value("best_mpjpe_mm", best_mpjpe_mm);
      if (file.sections.count("optimizer") != 0) optimizer_state = file.sections.at("optimizer");
      log->info("resuming from '{}': {} epoch {} step {}{}", last.string(), resumed_stage,
                resumed_epoch, resumed_step, resumed_complete ? " (complete)" : "");
    }
    // Replicas start equal: rank 0's weights (initialised or resumed) everywhere.
    if (dp) dp->broadcast(*net);
    if (writes_files()) {
      loss_log.open(out_dir / "loss_log.jsonl", std::ios::app);
      if (!loss_log)
        throw std::runtime_error((out_dir / "loss_log.jsonl").string() + ": cannot open");
    }

    TrainSummary summary;
    if (parts.end_to_end) {
      summary.stage1_steps = run_end_to_end(resumed_stage, resumed_epoch, resumed_step,
                                            resumed_complete, optimizer_state, last.string());
      return finish(kEndToEndStage, config.stage1.epochs(), summary.stage1_steps, summary);
    }
    const bool do1 = config.stages != "stage2";
    const bool do2 = config.stages != "stage1";
    if (do2 && config.stage2_ground_truth_heatmaps) {
      log->warn(
          "stage 2 reads the ground-truth heatmaps (train.stage2.heatmaps): a diagnostic "
          "of the lifting network; this model's poses from images mean nothing");
    }
    const bool stage1_done =
        resumed_stage == "stage2" || (resumed_stage == "stage1" && resumed_complete);
    if (do1 && !stage1_done) {
      bool resuming = resumed_stage == "stage1";
      // The weights a restart goes back to (the trunk's initial or ImageNet weights).
      std::vector<std::string> initial;
      for (auto* m : net->heatmap_modules())
        initial.push_back(serialize_module(*m));
      for (int attempt = 0;; ++attempt) {
        torch::optim::Adam adam(heatmap_parameters(), torch::optim::AdamOptions(config.stage1.lr)
                                                          .betas({0.9, 0.999})
                                                          .eps(1e-8)
                                                          .weight_decay(0.0));
        if (resuming && !optimizer_state.empty()) {
          deserialize_optimizer(adam, optimizer_state, last.string());
        }
        watch_for_restart = config.auto_restart && attempt < config.max_restarts &&
                            (!resuming || resumed_step < config.restart_horizon);
        try {
          summary.stage1_steps = run_stage(
              "stage1", config.stage1, adam, resuming ? resumed_epoch : 0,
              resuming ? resumed_step : 0, [this](const Batch& b) { return stage1_batch_loss(b); });
          break;
        } catch (const StageRestart& r) {
          ++summary.stage1_restarts;
          log->warn(
              "stage1: '{}' has not improved for {} steps at step {}: restarting stage 1 "
              "with a new decoder initialisation (restart {} of at most {})",
              r.term, config.restart_patience, r.step, summary.stage1_restarts,
              config.max_restarts);
          auto modules = net->heatmap_modules();
          for (size_t i = 0; i < modules.size(); ++i) {
            deserialize_module(*modules[i], initial[i], "initial weights");
            if (auto* hm = dynamic_cast<HeatmapNetImpl*>(modules[i])) {
              init_heatmap_decoder(*hm->decoder);
            }
          }
          if (dp) dp->broadcast(*net);  // rank 0's new decoder everywhere
          resuming = false;
        }
      }
      watch_for_restart = false;
      save_progress((out_dir / "stage1.ckpt").string(), "stage1", config.stage1.epochs(),
                    summary.stage1_steps, true, nullptr);
    }
    if (do2) {
      if (!do1 && config.init_checkpoint.empty() && resumed_stage.empty()) {
        log->warn(
            "stage 2 without stage 1 and without train.init_checkpoint: the frozen heatmap "
            "networks keep their random initialisation");
      }
      for (auto& p : heatmap_parameters())
        p.set_requires_grad(false);
      // A resumed stage 2 has its statistics in last.ckpt. A stage-2 init_checkpoint's decoder
      // was trained against its statistics, or against none if it predates them: keep those.
      if (resumed_stage != "stage2") {
        if (net->autoencoder->has_pose_statistics() || init_stage == "stage2") {
          log->info("stage 2 keeps the pose standardisation of '{}'{}", config.init_checkpoint,
                    net->autoencoder->has_pose_statistics() ? "" : " (none: an older checkpoint)");
        } else {
          standardise_stage2_targets();
          share_buffers();
        }
      }
      std::unique_ptr<torch::optim::Optimizer> opt;
      if (config.stage2_optimizer == "adam") {
        opt = std::make_unique<torch::optim::Adam>(net->autoencoder->parameters(),
                                                   torch::optim::AdamOptions(config.stage2.lr));
      } else {
        DAdaptSGDOptions o(config.stage2.lr);
        o.growth_rate(config.dadapt_growth_rate);
        o.d0(config.dadapt_d0);
        opt = std::make_unique<DAdaptSGD>(net->autoencoder->parameters(), o);
      }
      const bool resuming = resumed_stage == "stage2";
      if (resuming && resumed_complete) {
        log->info("stage 2 already complete in '{}'", last.string());
        summary.stage2_steps = resumed_step;
      } else {
        if (resuming && !optimizer_state.empty()) {
          deserialize_optimizer(*opt, optimizer_state, last.string());
        }
        summary.stage2_steps = run_stage("stage2", config.stage2, *opt,
                                         resuming ? resumed_epoch : 0, resuming ? resumed_step : 0,
                                         [this](const Batch& b) { return stage2_batch_loss(b); });
      }
      if (config.stage2_recalibrate_batchnorm > 0) {
        recalibrate_stage2_batchnorm(config.stage2_recalibrate_batchnorm);
      }
      save_progress((out_dir / "stage2.ckpt").string(), "stage2", config.stage2.epochs(),
                    summary.stage2_steps, true, nullptr);
    }
    return do2 ? finish("stage2", config.stage2.epochs(), summary.stage2_steps, summary)
               : finish("stage1", config.stage1.epochs(), summary.stage1_steps, summary);
  }

  // EgoGlass: one stage for every network, on train.stage1's schedule, with one Adam over all
  // parameters (the reference's three Adam optimisers at one rate are one Adam). Returns the
  // steps done.
  int64_t run_end_to_end(const std::string& resumed_stage, int resumed_epoch, int64_t resumed_step,
                         bool resumed_complete, const std::string& optimizer_state,
                         const std::string& last) {
    const std::string variant = to_string(config.model.variant);
    if (config.stages != "both") {
      throw std::invalid_argument(fmt::format(
          "train.stages {}: variant {} trains in one stage, end to end (on train.stage1's "
          "schedule); leave train.stages at both",
          config.stages, variant));
    }
    if (config.stage2_ground_truth_heatmaps) {
      throw std::invalid_argument(fmt::format(
          "train.stage2.heatmaps ground_truth: variant {} trains its heatmap networks with the "
          "pose, so there is no frozen stage 1 to replace",
          variant));
    }
    const bool resuming = resumed_stage == kEndToEndStage;
    if (resuming && resumed_complete) {
      log->info("{} already complete in '{}'", kEndToEndStage, last);
      return resumed_step;
    }
    if (!resuming && !net->autoencoder->has_pose_statistics()) {
      standardise_stage2_targets();
      share_buffers();
    }
    torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(config.stage1.lr)
                                                   .betas({0.9, 0.999})
                                                   .eps(1e-8)
                                                   .weight_decay(0.0));
    if (resuming && !optimizer_state.empty()) deserialize_optimizer(adam, optimizer_state, last);
    return run_stage(kEndToEndStage, config.stage1, adam, resuming ? resumed_epoch : 0,
                     resuming ? resumed_step : 0,
                     [this](const Batch& b) { return end_to_end_batch_loss(b); });
  }

  // Writes model.ckpt: the network after `stage`.
  TrainSummary finish(const std::string& stage, int epoch, int64_t step, TrainSummary summary) {
    CheckpointInfo info;
    info.model = config.model;
    info.stage = stage;
    info.epoch = epoch;
    info.step = step;
    info.training_config = config.to_json();
    summary.model_path = (out_dir / "model.ckpt").string();
    if (writes_files())
      write_checkpoint(summary.model_path, info, {{"model", serialize_module(*net)}});
    summary.final_loss = last_loss;
    log->info("training finished: {}", summary.model_path);
    return summary;
  }
};

Trainer::Trainer(TrainerConfig config, const SampleSource& train, const SampleSource* validation,
                 std::string out_dir)
    : impl_(std::make_unique<Impl>(std::move(config), train, validation, std::move(out_dir))) {}

Trainer::~Trainer() = default;

TrainSummary Trainer::run() {
  return impl_->run();
}

double Trainer::evaluate_mpjpe_mm(const SampleSource& source) {
  if (!impl_->net) impl_->build_network();
  return impl_->evaluate(source);
}

}  // namespace ego3dpose::model
