// GCC 12 reports -Wnull-dereference false positives inside inlined nlohmann::json and libtorch
// container code here (system headers, but the inlining point is this file).
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/model/lifter_trainer.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>

namespace ego3dpose::model {

namespace fs = std::filesystem;

void LifterTrainerConfig::load(ConfigReader& r) {
  r.get("steps", steps);
  r.check(steps >= 1, "steps", "must be at least 1");
  r.get("batch_size", batch_size);
  r.check(batch_size >= 2, "batch_size", "must be at least 2 (BatchNorm)");
  r.get("lr", lr);
  r.check(lr > 0.0 && std::isfinite(lr), "lr", "must be a positive number");
  r.get("final_lr_fraction", final_lr_fraction);
  r.check(final_lr_fraction >= 0.0 && final_lr_fraction <= 1.0, "final_lr_fraction",
          "must be in [0, 1]");
  r.get("warmup_steps", warmup_steps);
  r.check(warmup_steps >= 0, "warmup_steps", "must not be negative");
  r.get("weight_decay", weight_decay);
  r.check(weight_decay >= 0.0, "weight_decay", "must not be negative");
  r.get("real_fraction", real_fraction);
  r.check(real_fraction >= 0.0 && real_fraction <= 1.0, "real_fraction", "must be in [0, 1]");
  r.get("validate_every", validate_every);
  r.check(validate_every >= 1, "validate_every", "must be at least 1");
  r.get("log_every", log_every);
  r.check(log_every >= 1, "log_every", "must be at least 1");
  int64_t seed_value = static_cast<int64_t>(seed);
  r.get("seed", seed_value);
  r.check(seed_value >= 0, "seed", "must not be negative");
  seed = static_cast<uint64_t>(seed_value);
  r.get("threads", threads);
  r.check(threads >= 1, "threads", "must be at least 1");
  r.get("resume", resume);
  r.get("statistics_samples", statistics_samples);
  r.check(statistics_samples >= 2, "statistics_samples", "must be at least 2");
  r.get("gravity_dropout", gravity_dropout);
  r.check(gravity_dropout >= 0.0 && gravity_dropout <= 1.0, "gravity_dropout", "must be in [0, 1]");
  r.get("height_dropout", height_dropout);
  r.check(height_dropout >= 0.0 && height_dropout <= 1.0, "height_dropout", "must be in [0, 1]");
  context.load_errors(r);
}

std::string LifterTrainerConfig::to_json() const {
  return nlohmann::json{{"steps", steps},
                        {"batch_size", batch_size},
                        {"lr", lr},
                        {"final_lr_fraction", final_lr_fraction},
                        {"warmup_steps", warmup_steps},
                        {"weight_decay", weight_decay},
                        {"real_fraction", real_fraction},
                        {"validate_every", validate_every},
                        {"log_every", log_every},
                        {"seed", seed},
                        {"threads", threads},
                        {"resume", resume},
                        {"statistics_samples", statistics_samples},
                        {"gravity_dropout", gravity_dropout},
                        {"height_dropout", height_dropout},
                        {"tilt_error_deg", context.tilt_error_deg},
                        {"height_error_m", context.height_error_m}}
      .dump(2);
}

namespace {

struct KeypointBatch {
  torch::Tensor uv;          // (B, 2, NH, 2), or windows (B, T, 2, NH, 2)
  torch::Tensor confidence;  // (B, 2, NH), or (B, T, 2, NH)
  torch::Tensor pose_m;      // (B, J, 3): each window's current frame
  torch::Tensor context;     // (B, lifter_context_features), undefined for a lifter without
};

// What a window's lifter is told besides its keypoints: `context` as asked, each part dropped
// with its share (training), of the model's parts.
struct ContextDraw {
  const LifterConfig* lifter = nullptr;
  LifterContextOptions options;
  double gravity_dropout = 0.0;
  double height_dropout = 0.0;
  std::mt19937_64* rng = nullptr;
};

// `samples`: whole windows of `window` frames each, current frame first.
KeypointBatch to_batch(const std::vector<const KeypointSample*>& samples, size_t window, int64_t nh,
                       int64_t nj, const ContextDraw& draw) {
  const auto b = static_cast<int64_t>(samples.size() / window);
  std::vector<float> uv, conf, pose, context;
  uv.reserve(samples.size() * static_cast<size_t>(4 * nh));
  conf.reserve(samples.size() * static_cast<size_t>(2 * nh));
  pose.reserve(static_cast<size_t>(b * 3 * nj));
  for (size_t i = 0; i < samples.size(); ++i) {
    const KeypointSample* s = samples[i];
    for (size_t v = 0; v < 2; ++v) {
      if (s->uv[v].size() != static_cast<size_t>(2 * nh) ||
          s->confidence[v].size() != static_cast<size_t>(nh)) {
        throw std::invalid_argument(
            fmt::format("keypoint sample '{}': view {} has {} 2D joints, the model expects {}",
                        s->id, v, s->confidence[v].size(), nh));
      }
      uv.insert(uv.end(), s->uv[v].begin(), s->uv[v].end());
      conf.insert(conf.end(), s->confidence[v].begin(), s->confidence[v].end());
    }
    if (i % window != 0) continue;
    if (s->pose_local_m.size() != static_cast<size_t>(3 * nj)) {
      throw std::invalid_argument(fmt::format("keypoint sample '{}': {} pose values, expected {}",
                                              s->id, s->pose_local_m.size(), 3 * nj));
    }
    pose.insert(pose.end(), s->pose_local_m.begin(), s->pose_local_m.end());
    if (draw.lifter == nullptr || lifter_context_features(*draw.lifter) == 0) continue;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    LifterContextOptions options = draw.options;
    options.gravity =
        options.gravity && draw.lifter->gravity_input && u(*draw.rng) >= draw.gravity_dropout;
    options.height =
        options.height && draw.lifter->height_input && u(*draw.rng) >= draw.height_dropout;
    const std::vector<float> row = lifter_context_row(
        *draw.lifter, lifter_context_from_truth(s->down_left, s->pose_local_m, options, *draw.rng));
    context.insert(context.end(), row.begin(), row.end());
  }
  KeypointBatch batch;
  if (!context.empty()) {
    batch.context = torch::tensor(context).view({-1, lifter_context_features(*draw.lifter)});
  }
  const auto t = static_cast<int64_t>(window);
  batch.uv =
      t == 1 ? torch::tensor(uv).view({b, 2, nh, 2}) : torch::tensor(uv).view({b, t, 2, nh, 2});
  batch.confidence =
      t == 1 ? torch::tensor(conf).view({b, 2, nh}) : torch::tensor(conf).view({b, t, 2, nh});
  batch.pose_m = torch::tensor(pose).view({b, nj, 3});
  return batch;
}

// Appends sample `current`'s window (history_windows' indices, `window` per sample) to `out`.
void append_window(const KeypointSource& source, const std::vector<size_t>& windows, size_t window,
                   size_t current, std::vector<const KeypointSample*>& out) {
  for (size_t k = 0; k < window; ++k)
    out.push_back(&source.at(windows[current * window + k]));
}

torch::Tensor mpjpe_m(const torch::Tensor& pred, const torch::Tensor& gt) {
  return (pred - gt).norm(2, 2).mean();
}

// Each sample's per-joint errors (N×J, mm) of the lifter in eval mode; a temporal lifter reads
// each sample's window of the samples before it (history_windows).
std::vector<float> joint_errors_mm(GeometricLifter& lifter, const KeypointSource& source,
                                   int64_t nh, int64_t nj, const LifterContextOptions& context) {
  lifter->eval();
  torch::NoGradGuard no_grad;
  std::mt19937_64 rng(20270);  // the same errors every time: validations compare
  ContextDraw draw{&lifter->config, context, 0.0, 0.0, &rng};
  const auto window = static_cast<size_t>(lifter->window());
  const std::vector<size_t> windows = history_windows(source, lifter->config.history);
  std::vector<float> out;
  constexpr size_t kBatch = 1024;
  for (size_t first = 0; first < source.size(); first += kBatch) {
    std::vector<const KeypointSample*> samples;
    for (size_t i = first; i < std::min(source.size(), first + kBatch); ++i)
      append_window(source, windows, window, i, samples);
    const KeypointBatch b = to_batch(samples, window, nh, nj, draw);
    const torch::Tensor err =
        ((lifter->forward(b.uv, b.confidence, b.context) - b.pose_m).norm(2, 2) * 1000.0)
            .contiguous();
    out.insert(out.end(), err.data_ptr<float>(), err.data_ptr<float>() + err.numel());
  }
  return out;
}

double evaluate(GeometricLifter& lifter, const KeypointSource& source, int64_t nh, int64_t nj,
                const LifterContextOptions& context = {}) {
  const std::vector<float> errors = joint_errors_mm(lifter, source, nh, nj, context);
  double sum = 0.0;
  for (float e : errors)
    sum += static_cast<double>(e);
  return errors.empty() ? 0.0 : sum / static_cast<double>(errors.size());
}

double cosine_lr(const LifterTrainerConfig& c, int64_t step) {
  if (step < c.warmup_steps) {
    return c.lr * static_cast<double>(step + 1) / (static_cast<double>(c.warmup_steps) + 1.0);
  }
  const auto span = static_cast<double>(std::max<int64_t>(1, c.steps - c.warmup_steps));
  const double t = std::min(1.0, static_cast<double>(step - c.warmup_steps) / span);
  const double floor = c.lr * c.final_lr_fraction;
  return floor + 0.5 * (c.lr - floor) * (1.0 + std::cos(M_PI * t));
}

std::string format_duration(double seconds) {
  const auto s = static_cast<int64_t>(std::max(0.0, seconds));
  return fmt::format("{:02d}:{:02d}:{:02d}", s / 3600, (s / 60) % 60, s % 60);
}

}  // namespace

double lifter_mpjpe_mm(const std::string& checkpoint, const KeypointSource& samples, int threads,
                       const LifterContextOptions& context) {
  torch::set_num_threads(threads);
  CheckpointInfo info;
  Ego3DPoseNet net = load_model(checkpoint, &info);
  if (!net->lifter) throw CheckpointError(checkpoint + ": the model has no geometric lifter");
  return evaluate(net->lifter, samples, info.model.num_heatmaps(), info.model.num_joints(),
                  context);
}

std::vector<float> lifter_joint_errors_mm(const std::string& checkpoint,
                                          const KeypointSource& samples, int threads,
                                          const LifterContextOptions& context) {
  torch::set_num_threads(threads);
  CheckpointInfo info;
  Ego3DPoseNet net = load_model(checkpoint, &info);
  if (!net->lifter) throw CheckpointError(checkpoint + ": the model has no geometric lifter");
  return joint_errors_mm(net->lifter, samples, info.model.num_heatmaps(), info.model.num_joints(),
                         context);
}

LifterTrainSummary train_lifter(const LifterTrainerConfig& config, const ModelConfig& model,
                                const LifterTrainInputs& inputs, const std::string& out_dir) {
  auto log = log::get("model");
  if (!model.lifter.enabled) {
    throw std::invalid_argument("train_lifter: model.lifter.enabled is false");
  }
  const bool want_real = config.real_fraction > 0.0;
  if (want_real && (inputs.real_train == nullptr || inputs.real_train->size() == 0)) {
    throw std::invalid_argument(
        "train.lifter.real_fraction > 0 needs stage 1's keypoints of the training split");
  }
  if (config.real_fraction < 1.0 && !inputs.simulated) {
    throw std::invalid_argument(
        "train.lifter.real_fraction < 1 needs simulated keypoints (a motion source)");
  }
  torch::set_num_threads(config.threads);
  torch::manual_seed(config.seed);
  std::mt19937_64 rng(config.seed * 7919ULL + 17ULL);
  fs::create_directories(out_dir);
  const int64_t nh = model.num_heatmaps();
  const int64_t nj = model.num_joints();

  Ego3DPoseNet net(model);
  copy_heatmap_networks(net, inputs.base_checkpoint);
  GeometricLifter& lifter = net->lifter;
  lifter->set_geometry(inputs.geometry);

  // Resume, or estimate the output standardisation from the data the lifter will see.
  int64_t start_step = 0;
  double best_mm = std::numeric_limits<double>::infinity();
  std::string optimizer_state;
  const fs::path last = fs::path(out_dir) / "last.ckpt";
  if (config.resume && fs::exists(last)) {
    CheckpointFile file = read_checkpoint(last.string());
    deserialize_module(*net, file.sections.at("model"), last.string());
    const auto progress = nlohmann::json::parse(file.sections.at("trainer"));
    start_step = progress.at("step").get<int64_t>();
    best_mm = progress.value("best_validation_mm", best_mm);
    if (file.sections.count("optimizer") != 0) optimizer_state = file.sections.at("optimizer");
    log->info("lifter: resuming from '{}' at step {}", last.string(), start_step);
  } else {
    std::vector<double> sum(static_cast<size_t>(3 * nj), 0.0), sq(sum.size(), 0.0);
    size_t count = 0;
    // A lifter that works upright (model.lifter.gravity_frame) gives its output in the upright
    // frame wherever down is known: its standardisation is of poses in that frame.
    LifterContextOptions truth;
    truth.gravity = model.lifter.gravity_frame;
    truth.tilt_error_deg = 0.0;
    std::mt19937_64 unused_rng(0);
    auto add = [&](const KeypointSample& s) {
      std::vector<float> pose = s.pose_local_m;
      if (truth.gravity && s.down_left.size() == 3) {
        const std::vector<float> row = lifter_context_row(
            model.lifter, lifter_context_from_truth(s.down_left, {}, truth, unused_rng));
        const torch::Tensor r = lifter->upright_from_camera(
            torch::tensor(row).view({1, static_cast<int64_t>(row.size())}), 1)[0];
        const torch::Tensor upright =
            torch::matmul(torch::tensor(pose).view({nj, 3}), r.t()).contiguous();
        pose.assign(upright.data_ptr<float>(), upright.data_ptr<float>() + upright.numel());
      }
      for (size_t i = 0; i < sum.size(); ++i) {
        const double x = pose.at(i);
        sum[i] += x;
        sq[i] += x * x;
      }
      ++count;
    };
    const auto n = static_cast<size_t>(config.statistics_samples);
    if (config.real_fraction < 1.0) {
      for (const KeypointSample& s : inputs.simulated(n, 1))
        add(s);
    } else {
      for (size_t i = 0; i < std::min(n, inputs.real_train->size()); ++i)
        add(inputs.real_train->at(i * inputs.real_train->size() /
                                  std::min(n, inputs.real_train->size())));
    }
    std::vector<float> mean(sum.size()), std(sum.size());
    for (size_t i = 0; i < sum.size(); ++i) {
      const double m = sum[i] / static_cast<double>(count);
      mean[i] = static_cast<float>(m);
      std[i] =
          static_cast<float>(std::sqrt(std::max(0.0, sq[i] / static_cast<double>(count) - m * m)));
    }
    lifter->set_pose_statistics(mean, std);
    log->info("lifter: output standardisation from {} poses", count);
  }

  torch::optim::Adam adam(lifter->parameters(),
                          torch::optim::AdamOptions(config.lr).weight_decay(config.weight_decay));
  if (!optimizer_state.empty()) deserialize_optimizer(adam, optimizer_state, last.string());

  nlohmann::json full_config;
  full_config["model"] = nlohmann::json::parse(model.to_json());
  full_config["train"]["lifter"] = nlohmann::json::parse(config.to_json());
  full_config["train"]["base_checkpoint"] = inputs.base_checkpoint;
  write_file_atomically((fs::path(out_dir) / "config.json").string(), full_config.dump(2) + "\n");
  std::ofstream loss_log(fs::path(out_dir) / "loss_log.jsonl", std::ios::app);
  if (!loss_log) throw std::runtime_error(out_dir + "/loss_log.jsonl: cannot open");

  const std::string model_path = (fs::path(out_dir) / "model.ckpt").string();
  auto save = [&](const std::string& path, int64_t step, bool with_optimizer) {
    CheckpointInfo info;
    info.model = model;
    info.stage = "lifter";
    info.step = step;
    info.training_config = full_config.dump();
    std::map<std::string, std::string> sections{{"model", serialize_module(*net)}};
    if (with_optimizer) {
      sections["optimizer"] = serialize_optimizer(adam);
      nlohmann::json progress = {{"stage", "lifter"}, {"step", step}};
      if (std::isfinite(best_mm)) progress["best_validation_mm"] = best_mm;
      sections["trainer"] = progress.dump();
    }
    write_checkpoint(path, info, sections);
  };

  const auto batch = static_cast<size_t>(config.batch_size);
  const auto window = static_cast<size_t>(lifter->window());
  const std::vector<size_t> real_windows =
      want_real ? history_windows(*inputs.real_train, model.lifter.history) : std::vector<size_t>{};
  const size_t n_real =
      want_real
          ? static_cast<size_t>(std::lround(config.real_fraction * static_cast<double>(batch)))
          : 0;
  // Everything the model reads, with the configured errors; nothing dropped.
  LifterContextOptions told = config.context;
  told.gravity = model.lifter.gravity_input;
  told.height = model.lifter.height_input;
  const bool with_context = lifter_context_features(model.lifter) > 0;
  // Validation MPJPE: a lifter with a context is chosen on the mean of its scores with
  // everything and with nothing (it must serve both); `line` gets both, `record` their keys.
  auto validate = [&](std::string& line, nlohmann::json& record) {
    const double camera_mm = evaluate(lifter, *inputs.validation, nh, nj);
    if (!with_context) {
      line = fmt::format("validation MPJPE {:.2f} mm", camera_mm);
      record["validation_mpjpe_mm"] = camera_mm;
      return camera_mm;
    }
    const double told_mm = evaluate(lifter, *inputs.validation, nh, nj, told);
    const double mean_mm = 0.5 * (camera_mm + told_mm);
    line = fmt::format("validation MPJPE {:.2f} mm (camera only {:.2f}, with {} {:.2f})", mean_mm,
                       camera_mm,
                       told.height && told.gravity ? "gravity and height"
                       : told.gravity              ? "gravity"
                                                   : "height",
                       told_mm);
    record["validation_mpjpe_mm"] = mean_mm;
    record["validation_camera_only_mm"] = camera_mm;
    record["validation_with_context_mm"] = told_mm;
    return mean_mm;
  };
  if (inputs.validation != nullptr && inputs.validation->size() > 0) {
    // Where training starts (the mean pose, for a new lifter): the curve's first point.
    std::string line;
    nlohmann::json record{{"stage", "lifter"}, {"step", start_step}, {"elapsed_s", 0.0}};
    validate(line, record);
    log->info("lifter step {}: {}", start_step, line);
    loss_log << record.dump() << "\n";
  }
  const ContextDraw training_draw{&lifter->config, told, config.gravity_dropout,
                                  config.height_dropout, &rng};
  const auto t0 = std::chrono::steady_clock::now();
  double window_loss = 0.0;
  int window_steps = 0;
  LifterTrainSummary summary;
  for (int64_t step = start_step; step < config.steps; ++step) {
    const double lr = cosine_lr(config, step);
    for (auto& group : adam.param_groups())
      group.options().set_lr(lr);
    std::vector<KeypointSample> simulated;
    if (n_real < batch) simulated = inputs.simulated(batch - n_real, window);
    std::vector<const KeypointSample*> samples;
    for (const KeypointSample& s : simulated)
      samples.push_back(&s);
    for (size_t i = 0; i < n_real; ++i)
      append_window(*inputs.real_train, real_windows, window, rng() % inputs.real_train->size(),
                    samples);
    const KeypointBatch b = to_batch(samples, window, nh, nj, training_draw);
    lifter->train();
    // Each member learns on its own (the mean of their losses): an ensemble of independent
    // estimates, not one wider network.
    torch::Tensor loss;
    for (const torch::Tensor& member :
         lifter->forward_members_standardised(b.uv, b.confidence, b.context)) {
      const torch::Tensor l = mpjpe_m(lifter->pose_m(member, b.context), b.pose_m);
      loss = loss.defined() ? loss + l : l;
    }
    loss = loss / static_cast<double>(lifter->members.size());
    adam.zero_grad();
    loss.backward();
    adam.step();
    const double loss_m = loss.item<double>();
    if (!std::isfinite(loss_m)) {
      throw std::runtime_error(fmt::format("lifter step {}: loss is {}", step + 1, loss_m));
    }
    window_loss += loss_m;
    ++window_steps;
    const int64_t done = step + 1;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double steps_per_s = static_cast<double>(done - start_step) / std::max(elapsed, 1e-9);
    summary.samples_per_second = steps_per_s * static_cast<double>(batch);
    if (done % config.log_every == 0 || done == config.steps) {
      const double mean_mm = 1000.0 * window_loss / window_steps;
      log->info("lifter step {}/{} {:.0f} samples/s ETA {} lr {:.3g} train MPJPE {:.1f} mm", done,
                config.steps, summary.samples_per_second,
                format_duration(static_cast<double>(config.steps - done) / steps_per_s), lr,
                mean_mm);
      loss_log << nlohmann::json{{"stage", "lifter"},
                                 {"step", done},
                                 {"lr", lr},
                                 {"samples_per_s", summary.samples_per_second},
                                 {"elapsed_s", elapsed},
                                 {"mpjpe_mm", mean_mm}}
                      .dump()
               << "\n";
      loss_log.flush();
      window_loss = 0.0;
      window_steps = 0;
    }
    if (done % config.validate_every == 0 || done == config.steps) {
      if (inputs.validation != nullptr && inputs.validation->size() > 0) {
        std::string line;
        nlohmann::json record{{"stage", "lifter"}, {"step", done}, {"elapsed_s", elapsed}};
        const double mm = validate(line, record);
        log->info("lifter step {}: {}{}", done, line, mm < best_mm ? " (best)" : "");
        loss_log << record.dump() << "\n";
        loss_log.flush();
        if (mm < best_mm) {
          best_mm = mm;
          save(model_path, done, false);
        }
      } else {
        save(model_path, done, false);
      }
      save(last.string(), done, true);
    }
  }
  summary.steps = config.steps;
  summary.best_validation_mm = std::isfinite(best_mm) ? best_mm : 0.0;
  summary.model_path = model_path;
  if (!fs::exists(model_path)) save(model_path, config.steps, false);
  log->info("lifter: finished; model '{}'", model_path);
  return summary;
}

}  // namespace ego3dpose::model
