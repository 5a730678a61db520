#pragma once
// Training of the geometric lifter (docs/model.md "Geometric lifting"): stage 1 is taken from a
// trained checkpoint and frozen; the lifter learns from keypoint samples — simulated ones (motion
// capture + a model of stage 1's errors, cheap and unlimited) and/or stage 1's real outputs
// cached over a dataset's training split — and is chosen on stage 1's real outputs over the
// validation split. Torch-free public header for the CLI.
//
// Output folder: model.ckpt (stage 1 + the lifter with the lowest validation MPJPE; the last
// one without validation), last.ckpt (resume point: weights, optimiser, step), loss_log.jsonl,
// config.json.
//
// Thread contract: thread-bound; run() blocks and calls `simulated` from its own thread.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <ego3dpose/core/keypoints.hpp>
#include <ego3dpose/model/lifter_context.hpp>
#include <ego3dpose/model/lifter_geometry.hpp>
#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::model {

struct LifterTrainerConfig {
  int64_t steps = 20000;
  int batch_size = 256;
  double lr = 1e-3;
  // Cosine decay from lr to lr × final_lr_fraction over `steps`, after a linear warm-up.
  double final_lr_fraction = 0.01;
  int64_t warmup_steps = 200;
  double weight_decay = 0.0;  // Adam's L2 term
  // Share of each batch drawn from the cached real keypoints (the rest simulated); 1 = real only.
  double real_fraction = 0.0;
  int64_t validate_every = 1000;
  int log_every = 100;
  uint64_t seed = 0;
  int threads = 2;
  bool resume = true;
  // Poses used to estimate the output standardisation (drawn before training starts).
  int statistics_samples = 20000;
  // A lifter with a context (model.lifter.gravity_input / height_input) learns to do without
  // it too: the share of training windows whose down, and whose height, it is not told. The
  // errors of what it is told (training and validation alike) are `context`'s; validation scores
  // it both with everything it reads and with nothing, and chooses on the mean of the two.
  double gravity_dropout = 0.3;
  double height_dropout = 0.5;
  LifterContextOptions context;  // its gravity/height flags are the model's; keys below

  // Keys of the same names (section train.lifter; tilt_error_deg and height_error_m for
  // `context`). Errors name the key.
  void load(ConfigReader& reader);
  std::string to_json() const;
};

// Returns `n` simulated windows of `window` consecutive frames each (n × window samples, each
// window's current frame first, history_windows' order) with uv and confidence filled.
using SimulatedKeypoints = std::function<std::vector<KeypointSample>(size_t n, size_t window)>;

struct LifterTrainInputs {
  std::string base_checkpoint;  // trained stage 1 (any variant with joint heatmaps)
  LifterGeometry geometry;      // the cameras of the network inputs the data was made with
  // A split's frames in order (a temporal lifter reads each frame's predecessors).
  const KeypointSource* real_train = nullptr;
  const KeypointSource* validation = nullptr;
  SimulatedKeypoints simulated;  // may be empty when real_fraction is 1
};

struct LifterTrainSummary {
  int64_t steps = 0;
  double best_validation_mm = 0.0;  // 0 without validation
  double samples_per_second = 0.0;
  std::string model_path;
};

// MPJPE (mm) of a model's lifter on keypoint samples (stage 1 not run), told what `context`
// asks for of what the model reads (nothing by default), drawn with a fixed seed.
double lifter_mpjpe_mm(const std::string& checkpoint, const KeypointSource& samples, int threads,
                       const LifterContextOptions& context = {});
// Each sample's per-joint errors (N×J, mm, reference joint order) of a model's lifter.
std::vector<float> lifter_joint_errors_mm(const std::string& checkpoint,
                                          const KeypointSource& samples, int threads,
                                          const LifterContextOptions& context = {});

// `model`: the architecture of the result; its lifter must be enabled and its stage-1 part must
// match the base checkpoint's.
LifterTrainSummary train_lifter(const LifterTrainerConfig& config, const ModelConfig& model,
                                const LifterTrainInputs& inputs, const std::string& out_dir);

}  // namespace ego3dpose::model
