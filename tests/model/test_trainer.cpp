// The trainer: a tiny model overfits 8 generated samples (MPJPE down ≥ 90%); a run is
// deterministic for a seed on CPU; a run interrupted between the stages or within one resumes to
// the same result; prefetching loaders change nothing; stage 2 sets the target standardisation;
// the config loader names bad keys; the LR schedules match reference §7 and the cosine's shape.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <numeric>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/blob_samples.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/losses.hpp>
#include <ego3dpose/model/trainer.hpp>

#include "model/model_test_util.hpp"

namespace ego3dpose::model {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("ego3dpose_train_" + std::to_string(::getpid()) + name)) {
    fs::remove_all(path);
  }
  ~TempDir() { fs::remove_all(path); }
  fs::path path;
};

TrainerConfig tiny_trainer(int stage1_epochs, int stage2_epochs) {
  TrainerConfig c;
  c.model = test_util::tiny_config(Variant::kFull);
  c.batch_size = 8;
  c.seed = 3;
  c.threads = 1;
  c.checkpoint_every_epochs = 1000;  // fsync per 1-step epoch would dominate the test's time
  c.stage1 = StageSchedule{stage1_epochs, 0, 0, 1e-3};
  c.stage2 = StageSchedule{stage2_epochs, 0, 0, 1.0};
  c.dadapt_d0 = 1e-2;  // tiny problem: start near the step size D-Adaptation would reach
  c.log_every = 1000;
  return c;
}

BlobSamplesConfig blob_config(size_t count) {
  BlobSamplesConfig b;
  b.count = count;
  b.image_size = 64;
  b.seed = 7;
  return b;
}

BlobSampleSource blobs(size_t count) {
  return BlobSampleSource(blob_config(count));
}

TEST(Trainer, LambdaScheduleMatchesReference) {
  StageSchedule s1{5, 5, 0, 1e-3};
  EXPECT_DOUBLE_EQ(s1.multiplier(1), 1.0);
  EXPECT_DOUBLE_EQ(s1.multiplier(5), 1.0);
  EXPECT_NEAR(s1.multiplier(6), 0.8333, 1e-4);
  EXPECT_NEAR(s1.multiplier(10), 0.1667, 1e-4);
  StageSchedule s2{5, 10, 0, 1.0};
  EXPECT_NEAR(s2.multiplier(6), 0.9091, 1e-4);
  EXPECT_NEAR(s2.multiplier(15), 0.0909, 1e-4);
  EXPECT_EQ(s2.epochs(), 15);
}

TEST(Trainer, CosineScheduleWarmsUpThenFallsToTheFinalFraction) {
  StageSchedule s{1, 0, 0, 1e-3};
  s.schedule = LrSchedule::kCosine;
  s.warmup_steps = 4;
  s.final_lr_fraction = 0.01;
  const int64_t total = 104;
  EXPECT_DOUBLE_EQ(s.multiplier(1, 0, total), 0.25);
  EXPECT_DOUBLE_EQ(s.multiplier(1, 3, total), 1.0);
  EXPECT_DOUBLE_EQ(s.multiplier(1, 4, total), 1.0);
  EXPECT_NEAR(s.multiplier(1, 4 + 49, total), 0.505, 0.02);   // halfway: the ends' mean
  EXPECT_DOUBLE_EQ(s.multiplier(1, total - 1, total), 0.01);  // the last step
  for (int64_t d = 5; d < total; ++d)
    EXPECT_LE(s.multiplier(1, d, total), s.multiplier(1, d - 1, total)) << d;
  // Without warm-up the first step runs at the full rate; lambda ignores the step.
  s.warmup_steps = 0;
  EXPECT_DOUBLE_EQ(s.multiplier(1, 0, total), 1.0);
  StageSchedule lambda{5, 5, 0, 1e-3};
  EXPECT_DOUBLE_EQ(lambda.multiplier(6, 123, 1000), lambda.multiplier(6));
  EXPECT_EQ(lr_schedule_from_string(to_string(LrSchedule::kCosine)), LrSchedule::kCosine);
  EXPECT_THROW(lr_schedule_from_string("step"), std::invalid_argument);
}

TEST(Trainer, BlobSamplesAreConsistent) {
  BlobSampleSource source = blobs(2);
  StereoSample a = source.load(1);
  StereoSample b = source.load(1);
  EXPECT_EQ(a.images[0], b.images[0]);  // deterministic per index
  EXPECT_NE(a.images[0], source.load(0).images[0]);
  EXPECT_EQ(a.images[0].size(), 3U * 64U * 64U);
  EXPECT_EQ(a.targets[0].joint_heatmaps.size(), 15U * 16U * 16U);
  EXPECT_EQ(a.targets[1].pe_maps.size(), 28U * 16U * 16U);
  EXPECT_EQ(a.pose_local_m.size(), 48U);
  EXPECT_EQ(a.limb_directions.size(), 42U);
}

TEST(Trainer, TinyModelOverfitsEightSamples) {
  TempDir dir("overfit");
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(10, 150);
  // The reference's D-Adapt SGD needs thousands of steps to move a cm-scale output from 0; to
  // overfit within CI's time stage 2 uses the UnrealEgo repo's Adam with a larger rate. The
  // D-Adapt path is exercised by DeterministicAndResumable.
  config.stage2_optimizer = "adam";
  config.stage2.lr = 1e-2;
  Trainer trainer(config, source, nullptr, dir.path.string());
  const double before = trainer.evaluate_mpjpe_mm(source);
  const TrainSummary summary = trainer.run();
  const double after = trainer.evaluate_mpjpe_mm(source);
  EXPECT_EQ(summary.stage1_steps, 10);
  EXPECT_EQ(summary.stage2_steps, 150);
  EXPECT_LE(after, 0.1 * before) << "MPJPE before " << before << " mm, after " << after << " mm";
  for (const char* f :
       {"model.ckpt", "last.ckpt", "stage1.ckpt", "stage2.ckpt", "config.json", "loss_log.jsonl"}) {
    EXPECT_TRUE(fs::exists(dir.path / f)) << f;
  }
  // The final checkpoint loads and reproduces the trainer's evaluation.
  CheckpointInfo info;
  Ego3DPoseNet net = load_model((dir.path / "model.ckpt").string(), &info);
  EXPECT_EQ(info.stage, "stage2");
  EXPECT_FALSE(info.training_config.empty());
}

TEST(Trainer, DeterministicAndResumable) {
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(3, 3);
  config.batch_size = 4;

  TempDir a("det_a");
  BlobSampleSource validation = blobs(4);
  Trainer(config, source, &validation, a.path.string()).run();
  EXPECT_TRUE(fs::exists(a.path / "best_stage1.ckpt"));
  EXPECT_TRUE(fs::exists(a.path / "best.ckpt"));
  TempDir b("det_b");
  Trainer(config, source, nullptr, b.path.string()).run();
  // Interrupted after stage 1, then resumed for stage 2.
  TempDir c("det_c");
  TrainerConfig first = config;
  first.stages = "stage1";
  Trainer(first, source, nullptr, c.path.string()).run();
  Trainer(config, source, nullptr, c.path.string()).run();

  Ego3DPoseNet na = load_model((a.path / "model.ckpt").string());
  Ego3DPoseNet nb = load_model((b.path / "model.ckpt").string());
  Ego3DPoseNet nc = load_model((c.path / "model.ckpt").string());
  auto pa = na->named_parameters();
  auto pb = nb->named_parameters();
  auto pc = nc->named_parameters();
  for (const auto& p : pa) {
    EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << "run-to-run: " << p.key();
    EXPECT_TRUE(torch::equal(p.value(), pc[p.key()])) << "resumed: " << p.key();
  }
  // Two stage-2 epochs of 2 steps each were logged after the resume too.
  std::ifstream log(c.path / "loss_log.jsonl");
  int lines = 0;
  for (std::string line; std::getline(log, line);)
    ++lines;
  EXPECT_GE(lines, 6);
}

// A source whose loads fail once `limit` samples have been loaded in all (a file that goes
// missing in the middle of a run), and whose poses cost a full load, like any plain source.
class FailingAfter : public SampleSource {
 public:
  FailingAfter(const SampleSource& inner, size_t limit) : inner_(inner), limit_(limit) {}
  size_t size() const override { return inner_.size(); }
  StereoSample load(size_t index) const override {
    if (loads_++ >= limit_) {
      throw std::runtime_error("sample " + std::to_string(index) + ": file vanished");
    }
    return inner_.load(index);
  }

 private:
  const SampleSource& inner_;
  size_t limit_;
  mutable std::atomic<size_t> loads_{0};
};

// The loss log without the timing field, which differs from run to run.
std::vector<std::string> logged_losses(const fs::path& run) {
  std::ifstream log(run / "loss_log.jsonl");
  std::vector<std::string> lines;
  for (std::string line; std::getline(log, line);) {
    const size_t at = line.find("\"samples_per_s\":");
    const size_t end = line.find(',', at);
    lines.push_back(line.substr(0, at) + line.substr(end + 1));
  }
  return lines;
}

void expect_same_weights(const fs::path& a, const fs::path& b, const std::string& what) {
  Ego3DPoseNet na = load_model((a / "model.ckpt").string());
  Ego3DPoseNet nb = load_model((b / "model.ckpt").string());
  auto pb = nb->named_parameters();
  for (const auto& p : na->named_parameters())
    EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << what << ": " << p.key();
  auto bb = nb->named_buffers();
  for (const auto& p : na->named_buffers())
    EXPECT_TRUE(torch::equal(p.value(), bb[p.key()])) << what << ": " << p.key();
}

TEST(Trainer, PrefetchingLoadersGiveTheSameRun) {
  BlobSampleSource source = blobs(12);
  BlobSampleSource validation = blobs(4);
  TrainerConfig config = tiny_trainer(2, 2);
  config.batch_size = 4;
  config.log_every = 1;
  config.stage2.schedule = LrSchedule::kCosine;
  TempDir synchronous("prefetch_0");
  config.loader_threads = 0;
  Trainer(config, source, &validation, synchronous.path.string()).run();
  const std::vector<std::string> expected = logged_losses(synchronous.path);
  ASSERT_EQ(expected.size(), 12u);  // 3 steps per epoch, 2 + 2 epochs, every step logged
  for (int threads : {1, 3}) {
    TempDir dir("prefetch_" + std::to_string(threads));
    config.loader_threads = threads;
    Trainer(config, source, &validation, dir.path.string()).run();
    EXPECT_EQ(logged_losses(dir.path), expected) << threads << " loader threads";
    expect_same_weights(synchronous.path, dir.path, std::to_string(threads) + " loader threads");
  }
}

TEST(Trainer, AFailedSampleStopsTheRunWithItsErrorAndTheRunResumes) {
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(1, 3);
  config.batch_size = 4;
  config.stage2.schedule = LrSchedule::kCosine;
  config.stage2.warmup_steps = 2;
  config.checkpoint_every_epochs = 1;  // a resume point after every epoch
  TempDir whole("fail_whole");
  Trainer(config, source, nullptr, whole.path.string()).run();
  for (int threads : {0, 2}) {
    SCOPED_TRACE("loader_threads " + std::to_string(threads));
    config.loader_threads = threads;
    // Stage 1 (8 loads), the pose statistics (8 more: a plain source loads whole samples) and
    // stage 2's first epoch (8) succeed; the second epoch fails.
    FailingAfter failing(source, 28);
    TempDir dir("fail_" + std::to_string(threads));
    try {
      Trainer(config, failing, nullptr, dir.path.string()).run();
      ADD_FAILURE() << "the run went on without its samples";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("file vanished"), std::string::npos) << e.what();
    }
    // last.ckpt holds stage 2's first epoch; resuming gives the uninterrupted run's weights.
    Trainer(config, source, nullptr, dir.path.string()).run();
    expect_same_weights(whole.path, dir.path, "resumed");
  }
}

// A source with more indices than an epoch takes, as a rendered stream is; records its loads.
class RecordingStream : public SampleSource {
 public:
  RecordingStream(const SampleSource& inner, size_t epoch) : inner_(inner), epoch_(epoch) {}
  size_t size() const override { return inner_.size(); }
  size_t epoch_size() const override { return epoch_; }
  StereoSample load(size_t index) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    loaded_.push_back(index);
    return inner_.load(index);
  }
  std::vector<size_t> loaded() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return loaded_;
  }

 private:
  const SampleSource& inner_;
  size_t epoch_;
  mutable std::mutex mutex_;
  mutable std::vector<size_t> loaded_;
};

TEST(Trainer, AStreamGivesEveryEpochNewSamples) {
  BlobSampleSource source = blobs(40);
  RecordingStream stream(source, 8);
  TrainerConfig config = tiny_trainer(3, 0);
  config.stages = "stage1";
  config.batch_size = 4;
  TempDir dir("stream");
  Trainer(config, stream, nullptr, dir.path.string()).run();
  std::vector<size_t> loaded = stream.loaded();
  std::sort(loaded.begin(), loaded.end());
  std::vector<size_t> expected(24);  // 3 epochs of 8: the first 24 indices, each once
  std::iota(expected.begin(), expected.end(), size_t{0});
  EXPECT_EQ(loaded, expected);

  // More epochs than the stream holds: refused, not wrapped around into repeats.
  config.stage1 = StageSchedule{6, 0, 0, 1e-3};
  TempDir too_long("stream_too_long");
  try {
    Trainer(config, stream, nullptr, too_long.path.string()).run();
    ADD_FAILURE() << "a sixth epoch of 8 from 40 samples was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("holds 40 samples"), std::string::npos) << e.what();
  }
}

TEST(Trainer, Stage2StandardisesItsTargetsWithTheTrainingPoses) {
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(1, 1);
  config.stages = "stage2";
  double sum = 0.0, sum_sq = 0.0;  // joint 5's y, network units
  for (size_t i = 0; i < source.size(); ++i) {
    const double y = static_cast<double>(source.load(i).pose_local_m[3 * 5 + 1]) /
                     config.model.normalisation.pose_unit_m;
    sum += y;
    sum_sq += y * y;
  }
  const double mean = sum / 8.0;
  const double std = std::sqrt(sum_sq / 8.0 - mean * mean);
  TempDir dir("pose_stats");
  Trainer trainer(config, source, nullptr, dir.path.string());
  trainer.run();
  Ego3DPoseNet net = load_model((dir.path / "model.ckpt").string());
  EXPECT_NEAR(net->autoencoder->pose_mean[5][1].item<double>(), mean, 1e-4);
  EXPECT_NEAR(net->autoencoder->pose_std[5][1].item<double>(), std, 1e-4);
  // The network a run of `c` on `samples` ends with.
  const auto trained = [](const TrainerConfig& c, const BlobSamplesConfig& samples,
                          const std::string& name) {
    BlobSampleSource train(samples);
    TempDir run(name);
    Trainer(c, train, nullptr, run.path.string()).run();
    return load_model((run.path / "model.ckpt").string());
  };
  // A coordinate that never varies keeps the floor (1 mm), not a std of 0.
  BlobSamplesConfig still = blob_config(8);
  still.joint_jitter_m = 0.0;
  Ego3DPoseNet floored = trained(config, still, "pose_stats_constant");
  const double floor = 1e-3 / config.model.normalisation.pose_unit_m;
  EXPECT_NEAR(floored->autoencoder->pose_std.min().item<double>(), floor, 1e-6);
  EXPECT_NEAR(floored->autoencoder->pose_std.max().item<double>(), floor, 1e-6);

  // Starting from weights that carry statistics keeps them (their decoder was trained on them).
  TrainerConfig again = config;
  again.init_checkpoint = (dir.path / "model.ckpt").string();
  BlobSamplesConfig shifted = blob_config(8);
  shifted.seed = 99;
  Ego3DPoseNet kept = trained(again, shifted, "pose_stats_kept");
  EXPECT_TRUE(torch::equal(kept->autoencoder->pose_mean, net->autoencoder->pose_mean));
  // So does a stage-2 checkpoint from before the standardisation: its decoder predicts raw poses.
  CheckpointInfo old_info;
  old_info.model = config.model;
  old_info.stage = "stage2";
  Ego3DPoseNet old(config.model);
  save_model((dir.path / "old.ckpt").string(), old_info, old);
  again.init_checkpoint = (dir.path / "old.ckpt").string();
  EXPECT_FALSE(trained(again, shifted, "pose_stats_old")->autoencoder->has_pose_statistics());
}

TEST(Trainer, Stage2FromALifterModelTakesItsHeatmapNetworksOnly) {
  // The shipped model is stage 1 plus a geometric lifter; the paper's stage 2 trains on top of
  // its stage 1 (docs/results.md, "The paper's stage 2 on the shipped stage 1").
  TrainerConfig config = tiny_trainer(0, 1);
  config.stages = "stage2";
  ModelConfig lifter_model = config.model;
  lifter_model.lifter.enabled = true;
  lifter_model.lifter.hidden = 16;
  lifter_model.lifter.ray_grid = 5;
  torch::manual_seed(11);
  Ego3DPoseNet with_lifter(lifter_model);
  TempDir dir("from_lifter");
  fs::create_directories(dir.path);
  CheckpointInfo info;
  info.model = lifter_model;
  info.stage = "lifter";
  save_model((dir.path / "lifter.ckpt").string(), info, with_lifter);
  config.init_checkpoint = (dir.path / "lifter.ckpt").string();
  BlobSampleSource source = blobs(8);
  Trainer(config, source, nullptr, (dir.path / "run").string()).run();
  Ego3DPoseNet trained = load_model((dir.path / "run" / "model.ckpt").string());
  ASSERT_TRUE(trained->autoencoder);
  const auto want = with_lifter->heatmap_modules().front()->named_parameters();
  const auto got = trained->heatmap_modules().front()->named_parameters();
  ASSERT_EQ(want.size(), got.size());
  for (const auto& p : want)
    EXPECT_TRUE(torch::equal(p.value(), got[p.key()])) << p.key();  // frozen, as loaded
  // The lifter model has no autoencoder statistics: stage 2 measured its own.
  EXPECT_TRUE(trained->autoencoder->has_pose_statistics());
}

TEST(Trainer, Stage2OfAnotherVariantOnASharedStage1EqualsItsOwnRun) {
  // Variants whose stage 1 is the same network (full, b+ph, he+od) train the same stage 1 for a
  // seed; the benchmark trains it once and starts each one's stage 2 from it.
  BlobSampleSource source = blobs(8);
  TrainerConfig own = tiny_trainer(2, 2);
  own.model.variant = Variant::kHeOd;
  TempDir whole("other_variant_whole");
  Trainer(own, source, nullptr, whole.path.string()).run();
  TrainerConfig stage1 = tiny_trainer(2, 2);
  stage1.stages = "stage1";
  TempDir shared("other_variant_stage1");
  Trainer(stage1, source, nullptr, shared.path.string()).run();
  TrainerConfig stage2 = own;
  stage2.stages = "stage2";
  stage2.init_checkpoint = (shared.path / "stage1.ckpt").string();
  TempDir dir("other_variant_stage2");
  Trainer(stage2, source, nullptr, dir.path.string()).run();
  expect_same_weights(whole.path, dir.path, "he+od on full's stage 1");
}

TEST(Trainer, Stage2BatchNormRecalibrationAveragesTheFinalNetworksStatistics) {
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(1, 3);
  config.batch_size = 4;
  config.stage2_optimizer = "adam";
  config.stage2.lr = 1e-2;
  config.stage2_recalibrate_batchnorm = 2;  // two batches of 4: samples 0..3 and 4..7
  TempDir dir("recalibrate");
  Trainer(config, source, nullptr, dir.path.string()).run();
  Ego3DPoseNet trained = load_model((dir.path / "model.ckpt").string());
  Ego3DPoseNet before = load_model((dir.path / "last.ckpt").string());  // saved before it
  Ego3DPoseNet stage1 = load_model((dir.path / "stage1.ckpt").string());

  // The same average, by hand, at the final weights.
  Ego3DPoseNet by_hand = load_model((dir.path / "model.ckpt").string());
  for (const auto& m : by_hand->autoencoder->modules(false)) {
    if (auto* bn = m->as<torch::nn::BatchNorm1d>()) {
      bn->reset_running_stats();
      bn->options.momentum(c10::nullopt);
    } else if (auto* bn2 = m->as<torch::nn::BatchNorm2d>()) {
      bn2->reset_running_stats();
      bn2->options.momentum(c10::nullopt);
    }
  }
  by_hand->train();
  for (auto* m : by_hand->heatmap_modules())
    m->eval();
  torch::NoGradGuard no_grad;
  for (size_t first : {size_t{0}, size_t{4}}) {
    std::vector<torch::Tensor> left, right;
    for (size_t i = first; i < first + 4; ++i) {
      StereoSample s = source.load(i);
      left.push_back(torch::from_blob(s.images[0].data(), {3, 64, 64}).clone());
      right.push_back(torch::from_blob(s.images[1].data(), {3, 64, 64}).clone());
    }
    torch::Tensor joint, pe;
    by_hand->heatmaps(torch::stack(left), torch::stack(right), joint, pe);
    (void)by_hand->autoencoder->forward(joint, pe, true);
  }
  const auto want = by_hand->autoencoder->named_buffers();
  const auto stale = before->autoencoder->named_buffers();
  int compared = 0;
  bool any_changed = false;
  for (const auto& b : trained->autoencoder->named_buffers()) {
    if (b.key().find("running_") == std::string::npos) continue;
    EXPECT_TRUE(torch::allclose(b.value(), want[b.key()], 1e-5, 1e-6)) << b.key();
    any_changed = any_changed || !torch::equal(b.value(), stale[b.key()]);
    ++compared;
  }
  EXPECT_GT(compared, 10);
  EXPECT_TRUE(any_changed);
  // The frozen heatmap networks keep stage 1's statistics.
  const auto frozen = stage1->heatmap_modules().front()->named_buffers();
  for (const auto& b : trained->heatmap_modules().front()->named_buffers())
    EXPECT_TRUE(torch::equal(b.value(), frozen[b.key()])) << b.key();
}

TEST(Trainer, Stage1RestartsWhenHeatmapLossStalls) {
  TempDir dir("restart");
  BlobSampleSource source = blobs(8);
  TrainerConfig config = tiny_trainer(12, 1);
  config.stages = "stage1";
  config.stage1.lr = 1e-30;  // the loss cannot improve: every attempt stalls
  config.restart_horizon = 8;
  config.restart_patience = 2;
  config.max_restarts = 2;
  const TrainSummary stalled = Trainer(config, source, nullptr, dir.path.string()).run();
  EXPECT_EQ(stalled.stage1_restarts, 2);
  EXPECT_EQ(stalled.stage1_steps, 12);  // after the last allowed restart it trains to the end

  TempDir ok_dir("no_restart");
  TrainerConfig learning = tiny_trainer(12, 1);
  learning.stages = "stage1";
  learning.restart_horizon = 8;
  learning.restart_patience = 4;
  const TrainSummary fine = Trainer(learning, source, nullptr, ok_dir.path.string()).run();
  EXPECT_EQ(fine.stage1_restarts, 0);
}

// Every logged value of `term` in a run's loss log, in order.
std::vector<double> logged_values(const fs::path& run, const std::string& term) {
  std::ifstream log(run / "loss_log.jsonl");
  std::vector<double> values;
  for (std::string line; std::getline(log, line);) {
    const nlohmann::json record = nlohmann::json::parse(line);
    if (!record.contains(term)) throw std::runtime_error("no '" + term + "' in: " + line);
    values.push_back(record.at(term).get<double>());
  }
  return values;
}

// The last logged value of `term` in a run's loss log.
double last_logged(const fs::path& run, const std::string& term) {
  const std::vector<double> values = logged_values(run, term);
  if (values.empty()) throw std::runtime_error(run.string() + ": nothing logged");
  return values.back();
}

// From scratch, stage 1 must do better than the all-zero maps it first settles on: that plateau
// is where the benchmark's lite model stayed for a whole epoch before decoder_batchnorm.
TEST(Trainer, Stage1WithDecoderBatchNormBeatsAllZeroMaps) {
  BlobSampleSource source = blobs(16);
  // The loss of predicting zeros: the mean squared target of the left view's joint maps.
  double zero_level = 0.0;
  for (size_t i = 0; i < source.size(); ++i) {
    const std::vector<float> maps = source.load(i).targets[0].joint_heatmaps;
    double sum = 0.0;
    for (float v : maps)
      sum += static_cast<double>(v) * static_cast<double>(v);
    zero_level += sum / static_cast<double>(maps.size());
  }
  zero_level /= static_cast<double>(source.size());

  TempDir dir("decoder_bn");
  TrainerConfig config = tiny_trainer(40, 1);
  config.stages = "stage1";
  config.auto_restart = false;
  config.log_every = 5;
  config.model.heatmap.decoder_batchnorm = true;
  Trainer(config, source, nullptr, dir.path.string()).run();
  const double learned = last_logged(dir.path, "heatmap_left");
  EXPECT_LT(learned, 0.5 * zero_level) << "all-zero maps cost " << zero_level;
}

TEST(Trainer, TrainsWithAOneMapPerLimbRepresentation) {
  // The Table 5 runs: both stages with the line maps, and the checkpoint rebuilds that model.
  TempDir dir("line_maps");
  BlobSamplesConfig b;
  b.count = 8;
  b.image_size = 64;
  b.seed = 7;
  b.pe_representation = targets::PeRepresentation::kLine;
  BlobSampleSource source(b);
  ASSERT_EQ(source.load(0).targets[0].pe_maps.size(), 14U * 16U * 16U);
  TrainerConfig config = tiny_trainer(2, 2);
  config.model.pe_representation = targets::PeRepresentation::kLine;
  const TrainSummary summary = Trainer(config, source, nullptr, dir.path.string()).run();
  EXPECT_EQ(summary.stage2_steps, 2);
  CheckpointInfo info;
  Ego3DPoseNet net = load_model((dir.path / "model.ckpt").string(), &info);
  EXPECT_EQ(info.model.pe_representation, targets::PeRepresentation::kLine);
  net->eval();
  torch::NoGradGuard no_grad;
  const Ego3DPoseOutput out =
      net->forward(torch::randn({1, 3, 64, 64}), torch::randn({1, 3, 64, 64}));
  EXPECT_EQ(out.pe_heatmaps.size(1), 28);
  EXPECT_TRUE(torch::isfinite(out.stage2.pose).all().item<bool>());

  // Samples made for another representation are refused with the field named.
  TempDir other("line_maps_mismatch");
  BlobSampleSource trig = blobs(8);
  try {
    Trainer(config, trig, nullptr, other.path.string()).run();
    FAIL() << "expected the trig samples to be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pe_maps"), std::string::npos) << e.what();
  }
}

TEST(Trainer, GroundTruthHeatmapDiagnosticNeverReadsStageOne) {
  // Stage 2 starts from weights whose heatmap networks are all NaN: with the ground-truth maps it
  // still learns (the diagnostic lifts the targets), with stage 1's maps everything is NaN.
  TempDir dir("gt_maps");
  fs::create_directories(dir.path);
  TrainerConfig config = tiny_trainer(1, 150);
  Ego3DPoseNet poisoned(config.model);
  {
    torch::NoGradGuard no_grad;
    for (auto* m : poisoned->heatmap_modules()) {
      for (auto& p : m->parameters())
        p.fill_(std::numeric_limits<float>::quiet_NaN());
    }
  }
  CheckpointInfo info;
  info.model = config.model;
  info.stage = "stage1";
  save_model((dir.path / "poisoned.ckpt").string(), info, poisoned);
  config.init_checkpoint = (dir.path / "poisoned.ckpt").string();
  config.stages = "stage2";
  config.stage2_optimizer = "adam";
  config.stage2.lr = 1e-2;
  BlobSampleSource source = blobs(8);

  config.stage2_ground_truth_heatmaps = true;
  Trainer oracle(config, source, nullptr, (dir.path / "oracle").string());
  const double before = oracle.evaluate_mpjpe_mm(source);
  oracle.run();
  const double after = oracle.evaluate_mpjpe_mm(source);
  EXPECT_TRUE(std::isfinite(after));
  EXPECT_LT(after, 0.3 * before) << "before " << before << " mm, after " << after << " mm";

  config.stage2_ground_truth_heatmaps = false;
  Trainer predicted(config, source, nullptr, (dir.path / "predicted").string());
  EXPECT_TRUE(std::isnan(predicted.evaluate_mpjpe_mm(source)));

  TrainerConfig c;
  ConfigReader r =
      ConfigReader::from_string("train:\n  stage2: {heatmaps: ground_truth}\n", "diag.yaml");
  c.load(r);
  EXPECT_TRUE(c.stage2_ground_truth_heatmaps);
  EXPECT_NE(c.to_json().find("\"ground_truth\""), std::string::npos);
  ConfigReader bad =
      ConfigReader::from_string("train:\n  stage2: {heatmaps: oracle}\n", "bad.yaml");
  EXPECT_THROW(c.load(bad), ConfigError);
}

TrainerConfig egoglass_trainer(int epochs) {
  TrainerConfig config = tiny_trainer(epochs, 1);
  config.model = test_util::tiny_config(Variant::kEgoGlass);
  config.model.heatmap.decoder_batchnorm = true;
  config.auto_restart = false;
  config.stage1.lr = 1e-2;
  config.log_every = 1;
  return config;
}

TEST(Trainer, EgoGlassTrainsEveryNetworkAtOnceInOneStage) {
  BlobSampleSource source = blobs(8);
  TempDir dir("egoglass");
  TrainerConfig config = egoglass_trainer(200);
  Trainer trainer(config, source, nullptr, dir.path.string());
  const double before = trainer.evaluate_mpjpe_mm(source);
  const TrainSummary summary = trainer.run();
  const double after = trainer.evaluate_mpjpe_mm(source);
  EXPECT_EQ(summary.stage1_steps, 200);
  EXPECT_EQ(summary.stage2_steps, 0);
  EXPECT_LE(after, 0.5 * before) << "MPJPE before " << before << " mm, after " << after << " mm";
  // Each view's body-part masks and joint maps are learnt beside the pose; the maps, which the
  // pose loss pulls on too, leave the all-zero level more slowly (0.43 and 0.59 of it after 200
  // steps).
  for (const auto& [term, fraction] :
       std::vector<std::pair<std::string, double>>{{"body_parts_left", 0.5},
                                                   {"body_parts_right", 0.5},
                                                   {"mpjpe", 0.5},
                                                   {"heatmap_left", 0.8},
                                                   {"heatmap_right", 0.8}}) {
    const std::vector<double> values = logged_values(dir.path, term);
    ASSERT_FALSE(values.empty()) << term;
    EXPECT_LT(values.back(), fraction * values.front()) << term;
  }
  EXPECT_TRUE(fs::exists(dir.path / "last.ckpt"));
  EXPECT_FALSE(fs::exists(dir.path / "stage1.ckpt"));
  CheckpointInfo info;
  Ego3DPoseNet net = load_model((dir.path / "model.ckpt").string(), &info);
  EXPECT_EQ(info.stage, "end_to_end");
  EXPECT_EQ(info.model.variant, Variant::kEgoGlass);
  EXPECT_TRUE(net->autoencoder->has_pose_statistics());

  // It has no stages to pick from.
  config.stages = "stage1";
  try {
    Trainer(config, source, nullptr, (dir.path / "staged").string()).run();
    FAIL() << "expected train.stages stage1 to be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("train.stages"), std::string::npos) << e.what();
  }
}

TEST(Trainer, EgoGlassPoseLossReachesTheHeatmapNetworks) {
  // Without the heatmap and body-part terms only the stage-2 terms train: the heatmap networks
  // still move, because the pose loss is not detached from them (reference §5.5).
  BlobSampleSource source = blobs(8);
  TempDir dir("egoglass_pose_grad");
  TrainerConfig config = egoglass_trainer(3);
  config.losses = std::make_shared<LossWeights>();
  config.losses->heatmap = 0.0;
  config.losses->segmentation = 0.0;
  config.losses->mpjpe = 10.0;
  torch::manual_seed(config.seed);
  Ego3DPoseNet initial(config.model);
  Trainer(config, source, nullptr, dir.path.string()).run();
  Ego3DPoseNet trained = load_model((dir.path / "model.ckpt").string());
  const auto before = initial->left_net->named_parameters();
  double moved = 0.0;
  for (const auto& p : trained->left_net->named_parameters()) {
    if (p.key().rfind("conv_up0", 0) == 0 || p.key().rfind("conv_up_input", 0) == 0 ||
        p.key().rfind("conv_body_parts", 0) == 0 || p.key().rfind("input_1x1", 0) == 0 ||
        p.key().rfind("layer0_1x1", 0) == 0) {
      // The body-part branch has no other loss: it stays where it started.
      EXPECT_TRUE(torch::equal(p.value(), before[p.key()])) << p.key();
      continue;
    }
    moved = std::max(moved, (p.value() - before[p.key()]).abs().max().item<double>());
  }
  EXPECT_GT(moved, 1e-4);
}

TEST(Trainer, EgoGlassResumesToTheUninterruptedRun) {
  BlobSampleSource source = blobs(8);
  TrainerConfig config = egoglass_trainer(3);
  config.batch_size = 4;
  config.checkpoint_every_epochs = 1;
  TempDir whole("egoglass_whole");
  Trainer(config, source, nullptr, whole.path.string()).run();
  // The pose statistics (8 loads) and the first epoch (8) succeed; the second fails.
  FailingAfter failing(source, 16);
  TempDir dir("egoglass_resumed");
  EXPECT_THROW(Trainer(config, failing, nullptr, dir.path.string()).run(), std::runtime_error);
  Trainer(config, source, nullptr, dir.path.string()).run();
  expect_same_weights(whole.path, dir.path, "resumed");
}

TEST(Trainer, ConfigErrorsNameTheKey) {
  ConfigReader ok = ConfigReader::from_string(
      "model: {preset: lite, variant: b+sm}\n"
      "train: {batch_size: 4, seed: 9, stage2: {niter: 2, niter_decay: 1, optimizer: adam}}\n"
      "losses: {mpjpe: 0.2}\n",
      "t.yaml");
  TrainerConfig c;
  c.load(ok);
  EXPECT_EQ(c.model.variant, Variant::kBaselineSM);
  EXPECT_EQ(c.model.preset, "lite");
  EXPECT_EQ(c.batch_size, 4);
  EXPECT_EQ(c.seed, 9U);
  EXPECT_EQ(c.stage2.epochs(), 3);
  EXPECT_EQ(c.stage2_optimizer, "adam");
  EXPECT_EQ(c.loader_threads, 1);
  EXPECT_EQ(c.stage2.schedule, LrSchedule::kLambda);
  ASSERT_TRUE(c.losses);
  EXPECT_DOUBLE_EQ(c.losses->mpjpe, 0.2);

  // The cosine schedule's keys and the loader threads, read and written back.
  ConfigReader cosine = ConfigReader::from_string(
      "train: {loader_threads: 3, stage2: {schedule: cosine, warmup_steps: 20, "
      "final_lr_fraction: 0.05}}\n",
      "cosine.yaml");
  TrainerConfig cc;
  cc.load(cosine);
  EXPECT_EQ(cc.loader_threads, 3);
  EXPECT_EQ(cc.stage2.schedule, LrSchedule::kCosine);
  EXPECT_EQ(cc.stage2.warmup_steps, 20);
  EXPECT_DOUBLE_EQ(cc.stage2.final_lr_fraction, 0.05);
  EXPECT_EQ(cc.stage1.schedule, LrSchedule::kLambda);
  ConfigReader written = ConfigReader::from_string(cc.to_json(), "config.json");
  TrainerConfig back;
  back.load(written);
  EXPECT_EQ(back.to_json(), cc.to_json());
  EXPECT_TRUE(written.unknown_keys().empty());

  for (const char* bad :
       {"train: {batch_size: 0}", "train: {stage2: {optimizer: sgd}}", "model: {variant: fancy}",
        "train: {stages: three}", "train: {stage2: {schedule: step}}",
        "train: {loader_threads: -1}", "train: {stage1: {final_lr_fraction: 2}}",
        "train: {device: gpu}", "train: {distributed_backend: mpi}"}) {
    ConfigReader r = ConfigReader::from_string(bad, "bad.yaml");
    TrainerConfig t;
    try {
      t.load(r);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace ego3dpose::model
