// The geometric lifter's data path end to end on a tiny rendered dataset: the motion-only source
// plans the same frames as `synth` and gives the same ground truth the dataset loader reads back
// from the written files; `ego3dpose train` with train.stages: lifter caches stage 1's keypoints,
// trains on simulated and real keypoints, and writes a model that PoseEstimator serves.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>

#include "commands.hpp"
#include "lifter_data.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"
#include "synth_setup.hpp"

namespace ego3dpose::app {
namespace {

constexpr uint64_t kSeed = 5;

std::string synth_config(const test::TempDir& dir) {
  return dir.write("synth.yaml",
                   "rig: " EGO3DPOSE_SOURCE_DIR
                   "/config/rigs/glasses-kb-1024.yaml\n"
                   "image_mode: direct256\nmotion_paths: []\nprocedural: true\n"
                   "frames_per_sequence: 3\nframe_stride: 2\nsubjects: 6\nthreads: 2\n");
}

// A dataset of 10 sequences × 3 frames, rendered once for the whole test program.
const test::TempDir& dataset_dir() {
  static const test::TempDir dir;
  static const bool rendered = [] {
    test::run_subcommand(add_synth_command,
                         {"synth", "--config", synth_config(dir), "--out", dir.file("data"),
                          "--frames", "30", "--seed", std::to_string(kSeed)});
    return true;
  }();
  (void)rendered;
  return dir;
}

TEST(MotionKeypoints, EqualTheGroundTruthTheDatasetLoaderReadsBack) {
  const test::TempDir& dir = dataset_dir();
  SynthSetup setup = load_synth_setup(dir.file("synth.yaml"));
  const std::unique_ptr<CameraModel> left = network_input_camera(*setup.render[0], 0, 256);
  const std::unique_ptr<CameraModel> right = network_input_camera(*setup.render[1], 1, 256);
  sim::SynthGenerator generator(setup.config, setup.rig, std::move(setup.render[0]),
                                std::move(setup.render[1]), kSeed);
  sim::MotionKeypointStream stream(generator, {left->clone(), right->clone()}, sim::Split::kTrain,
                                   0);
  size_t compared = 0;
  for (const char* split : {"train", "validation", "test"}) {
    const auto source = data::DatasetSource::open(dir.file("data"), split);
    for (size_t i = 0; i < source->size(); ++i) {
      const StereoSample sample = source->load(i);
      // <...>/<motion>_<index>/frame_<f>
      std::smatch m;
      ASSERT_TRUE(std::regex_search(sample.id, m, std::regex("_(\\d{5})/frame_(\\d+)$")))
          << sample.id;
      const int index = std::stoi(m[1]);
      const auto frame = static_cast<size_t>(std::stoi(m[2]));
      const KeypointSample want = stream.samples_of(generator.make_sequence(index)).at(frame);
      const KeypointSample got = keypoint_sample(sample, [&] {
        model::PoseEstimate e;  // keypoint_sample needs predictions; any will do here
        e.keypoints_uv.assign(60, 0.0F);
        e.keypoint_confidence.assign(30, 0.0F);
        return e;
      }());
      for (size_t v = 0; v < 2; ++v) {
        ASSERT_EQ(got.gt_uv[v].size(), want.gt_uv[v].size());
        for (size_t k = 0; k < got.gt_uv[v].size(); ++k)
          EXPECT_NEAR(got.gt_uv[v][k], want.gt_uv[v][k], 1e-3) << sample.id;
        EXPECT_EQ(got.gt_state[v], want.gt_state[v]) << sample.id;
      }
      for (size_t k = 0; k < want.pose_local_m.size(); ++k)
        EXPECT_NEAR(got.pose_local_m[k], want.pose_local_m[k], 1e-5) << sample.id;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 30U);
}

// In `dir`: an untrained tiny stage 1 (base.ckpt), keypoints as a well-trained stage 1 would give
// them (kp/validation.kpt, kp/extra.kpt), the synth config and a lifter config; returns the
// lifter config's path.
std::string prepare_lifter_run(const test::TempDir& data, const test::TempDir& dir) {
  // An untrained stage 1 with tiny widths at the dataset's 256-px input.
  model::ModelConfig base = model::ModelConfig::from_preset("lite");
  base.heatmap.trunk_width = 8;
  base.heatmap.lateral = {8, 8, 12, 16};
  base.heatmap.up = {8, 8, 16};
  base.normalisation.pose_unit_m = 1.0;
  {
    model::Ego3DPoseNet net(base);
    model::CheckpointInfo info;
    info.model = base;
    info.stage = "stage1";
    model::save_model(dir.file("base.ckpt"), info, net);
  }
  // The tiny set has few validation frames: choose on the training split's keypoints instead,
  // made as a well-trained stage 1 would give them (1 px off, confident) so that the error
  // model fitted on them simulates informative inputs and the lifter has something to learn.
  test::run_subcommand(
      add_keypoints_command,
      {"keypoints", "--model", dir.file("base.ckpt"), "--data", data.file("data"), "--split",
       "train", "--out", dir.file("kp/validation.kpt"), "--threads", "1"});
  {
    KeypointSet set = read_keypoint_file(dir.file("kp/validation.kpt"));
    for (KeypointSample& s : set.samples()) {
      for (size_t v = 0; v < 2; ++v) {
        for (size_t k = 0; k < s.uv[v].size(); ++k)
          s.uv[v][k] = std::clamp(s.gt_uv[v][k] + 1.0F, 0.0F, 255.0F);
        for (size_t k = 0; k < s.confidence[v].size(); ++k)
          s.confidence[v][k] = s.gt_state[v][k] == JointViewState::kOutOfView ? 0.05F : 0.9F;
      }
    }
    write_keypoint_file(dir.file("kp/validation.kpt"), set.samples(), 256);
    // Keypoints of further rendered frames (data.extra_train_keypoints) join the real ones.
    write_keypoint_file(dir.file("kp/extra.kpt"), set.samples(), 256);
  }
  const std::string config = dir.write(
      "lifter.yaml",
      "model:\n"
      "  preset: lite\n"
      "  normalisation: {pose_unit_m: 1.0}\n"
      "  heatmap: {trunk_width: 8, lateral: [8, 8, 12, 16], up: [8, 8, 16]}\n"
      "  lifter: {enabled: true, hidden: 64, blocks: 1}\n"
      "train:\n"
      "  stages: lifter\n"
      "  init_checkpoint: base.ckpt\n"
      "  lifter: {steps: 60, batch_size: 32, real_fraction: 0.25, validate_every: 30, log_every: "
      "10,\n"
      "           warmup_steps: 5, statistics_samples: 500, threads: 1}\n"
      "data: {keypoints_dir: kp, keypoints_every: 2, extra_train_keypoints: [kp/extra.kpt]}\n"
      "motion: {synth_config: synth.yaml, seed: 5, first_sequence: 1000, pool_size: 1000}\n");
  std::filesystem::copy_file(data.file("synth.yaml"), dir.file("synth.yaml"));
  return config;
}

// The records of a run's loss log (one JSON object a line) that have `key`.
std::vector<nlohmann::json> loss_log_records(const std::string& path, const std::string& key) {
  std::ifstream log(path);
  std::vector<nlohmann::json> out;
  for (std::string line; std::getline(log, line);) {
    auto j = nlohmann::json::parse(line);
    if (j.contains(key)) out.push_back(std::move(j));
  }
  return out;
}

TEST(LifterTraining, LearnsFromSimulatedAndRealKeypointsAndServes) {
  const test::TempDir& data = dataset_dir();
  test::TempDir dir;
  const std::string config = prepare_lifter_run(data, dir);
  test::run_subcommand(add_train_command, {"train", "--config", config, "--data", data.file("data"),
                                           "--out", dir.file("run")});
  // It cached the training split's keypoints (every 2nd frame) and logged its progress.
  EXPECT_TRUE(std::filesystem::exists(dir.file("kp/train-every2.kpt")));
  std::ifstream log(dir.file("run/loss_log.jsonl"));
  std::vector<double> train_mm, validation_mm;
  for (std::string line; std::getline(log, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j.contains("mpjpe_mm")) train_mm.push_back(j["mpjpe_mm"].get<double>());
    if (j.contains("validation_mpjpe_mm")) validation_mm.push_back(j["validation_mpjpe_mm"]);
  }
  EXPECT_EQ(train_mm.size(), 6U);
  ASSERT_EQ(validation_mm.size(), 3U);  // at the mean pose, then every 30 steps
  EXPECT_LT(validation_mm.back(), 0.8 * validation_mm.front());  // it learns

  model::PoseEstimatorConfig ec;
  ec.checkpoint = dir.file("run/model.ckpt");
  ec.threads = 1;
  ec.warmup_runs = 0;
  model::PoseEstimator estimator(ec);
  EXPECT_TRUE(estimator.model_config().lifter.enabled);
  const std::vector<float> input(estimator.floats_per_pair(), 0.1F);
  const model::PoseEstimate e = estimator.estimate(input.data());
  ASSERT_EQ(e.joints_m.size(), 48U);
  for (float v : e.joints_m)
    EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(e.keypoints_uv.size(), 60U);
  EXPECT_TRUE(e.joint_error_mm.empty());  // no joint error tables yet

  // Joint error tables fitted on keypoints (here the same frames, pooled until there are enough
  // for the tables) are written with the model, which then states them when it serves and
  // reports their reliability.
  std::vector<std::string> fit = {"keypoints", "--model", dir.file("run/model.ckpt"),
                                  "--fit-joint-errors", dir.file("run/stated.ckpt")};
  const size_t frames = read_keypoint_file(dir.file("kp/validation.kpt")).size();
  for (size_t pooled = 0; pooled < 200; pooled += frames) {
    fit.push_back("--from");
    fit.push_back(dir.file("kp/validation.kpt"));
  }
  testing::internal::CaptureStdout();
  test::run_subcommand(add_keypoints_command, fit);
  const std::string report = testing::internal::GetCapturedStdout();
  EXPECT_NE(report.find("joint error tables fitted on"), std::string::npos) << report;
  ec.checkpoint = dir.file("run/stated.ckpt");
  model::PoseEstimator stating(ec);
  EXPECT_TRUE(stating.states_joint_errors());
  EXPECT_EQ(stating.estimate(input.data()).joint_error_mm.size(), 16U);
  testing::internal::CaptureStdout();
  test::run_subcommand(add_keypoints_command, {"keypoints", "--model", dir.file("run/stated.ckpt"),
                                               "--from", dir.file("kp/validation.kpt")});
  const std::string reliability = testing::internal::GetCapturedStdout();
  EXPECT_NE(reliability.find("stated errors by decile"), std::string::npos) << reliability;
  // Too few frames for the tables: refused, saying so.
  try {
    test::run_subcommand(add_keypoints_command, {"keypoints", "--model", dir.file("run/model.ckpt"),
                                                 "--from", dir.file("kp/validation.kpt"),
                                                 "--fit-joint-errors", dir.file("run/few.ckpt")});
    FAIL() << "joint error tables fitted on " << frames << " frames";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("too few"), std::string::npos) << error.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("run/few.ckpt")));

  // Extra keypoints of other images than the model's are refused, naming the key and the file.
  write_keypoint_file(dir.file("kp/extra.kpt"),
                      read_keypoint_file(dir.file("kp/validation.kpt")).samples(), 128);
  try {
    test::run_subcommand(add_train_command, {"train", "--config", config, "--data",
                                             data.file("data"), "--out", dir.file("again")});
    FAIL() << "keypoints of 128-px images accepted";
  } catch (const ConfigError& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find("extra_train_keypoints"), std::string::npos) << what;
    EXPECT_NE(what.find(dir.file("kp/extra.kpt")), std::string::npos) << what;
    EXPECT_NE(what.find("128 px"), std::string::npos) << what;
  }
  // Cached keypoints read without mirror averaging do not train a lifter that has it.
  try {
    test::run_subcommand(add_train_command,
                         {"train", "--config", config, "--data", data.file("data"), "--out",
                          dir.file("mirrored"), "--set", "model.lifter.mirror_average=true"});
    FAIL() << "keypoints read without mirror averaging accepted";
  } catch (const std::invalid_argument& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find(dir.file("kp/validation.kpt")), std::string::npos) << what;
    EXPECT_NE(what.find("mirror_average"), std::string::npos) << what;
  }
  // With no real keypoints in the batches but the errors taken from the training split's, the
  // training keypoints are still cached (and the lifter still learns), with pose augmentation.
  std::filesystem::create_directories(dir.file("kp2"));
  std::filesystem::copy_file(dir.file("kp/validation.kpt"), dir.file("kp2/validation.kpt"));
  test::run_subcommand(add_train_command, {"train",
                                           "--config",
                                           config,
                                           "--data",
                                           data.file("data"),
                                           "--out",
                                           dir.file("from-train"),
                                           "--set",
                                           "data.keypoints_dir=kp2",
                                           "--set",
                                           "data.extra_train_keypoints=[]",
                                           "--set",
                                           "train.lifter.real_fraction=0",
                                           "--set",
                                           "motion.errors_from=train",
                                           "--set",
                                           "motion.limb_swap=0.5",
                                           "--set",
                                           "motion.bone_noise_rad=0.1",
                                           "--set",
                                           "motion.head_turn_deg=5"});
  EXPECT_TRUE(std::filesystem::exists(dir.file("kp2/train-every2.kpt")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("from-train/model.ckpt")));
  for (const std::string bad : {"motion.errors_from=test", "motion.limb_swap=1.5",
                                "motion.bone_noise_rad=-0.1", "motion.head_turn_deg=-1"}) {
    try {
      test::run_subcommand(add_train_command,
                           {"train", "--config", config, "--data", data.file("data"), "--out",
                            dir.file("bad"), "--set", bad});
      FAIL() << bad << " accepted";
    } catch (const ConfigError& error) {
      const std::string what = error.what();
      const std::string key =
          bad.substr(std::string("motion.").size(), bad.find('=') - std::string("motion.").size());
      EXPECT_NE(what.find(key), std::string::npos) << what;
    }
  }

  // A temporal lifter learns from windows of consecutive frames, simulated and real, which
  // every-2nd-frame keypoints do not have.
  try {
    test::run_subcommand(add_train_command,
                         {"train", "--config", config, "--data", data.file("data"), "--out",
                          dir.file("bad"), "--set", "model.lifter.history=2"});
    FAIL() << "a temporal lifter accepted every 2nd frame's keypoints";
  } catch (const ConfigError& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find("keypoints_every"), std::string::npos) << what;
  }
  const std::vector<std::string> temporal_args = {"train",
                                                  "--config",
                                                  config,
                                                  "--data",
                                                  data.file("data"),
                                                  "--out",
                                                  dir.file("temporal"),
                                                  "--set",
                                                  "model.lifter.history=2",
                                                  "--set",
                                                  "data.keypoints_every=1",
                                                  "--set",
                                                  "data.extra_train_keypoints=[]"};
  // Its frames are the motion source's frame_stride / fps apart, and the checkpoint must say so.
  try {
    std::vector<std::string> args = temporal_args;
    args.insert(args.end(), {"--set", "model.lifter.history_interval_s=0.1"});
    test::run_subcommand(add_train_command, args);
    FAIL() << "a history interval other than the motion source's accepted";
  } catch (const ConfigError& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find("history_interval_s"), std::string::npos) << what;
    EXPECT_NE(what.find("0.0667"), std::string::npos) << what;
  }
  test::run_subcommand(add_train_command, temporal_args);
  std::ifstream temporal_log(dir.file("temporal/loss_log.jsonl"));
  std::vector<double> temporal_mm;
  for (std::string line; std::getline(temporal_log, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j.contains("validation_mpjpe_mm")) temporal_mm.push_back(j["validation_mpjpe_mm"]);
  }
  ASSERT_EQ(temporal_mm.size(), 3U);
  EXPECT_LT(temporal_mm.back(), 0.8 * temporal_mm.front());
  ec.checkpoint = dir.file("temporal/model.ckpt");
  model::PoseEstimator temporal(ec);
  EXPECT_EQ(temporal.model_config().lifter.history, 2);
  for (int frame = 0; frame < 3; ++frame) {
    for (float v : temporal.estimate(input.data()).joints_m)
      EXPECT_TRUE(std::isfinite(v));
  }
}

TEST(LifterTraining, AGravityAndHeightLifterLearnsToServeWithAndWithoutThem) {
  const test::TempDir& data = dataset_dir();
  test::TempDir dir;
  const std::string config = prepare_lifter_run(data, dir);
  // The rendered frames know their camera poses: the keypoints cached from them keep down.
  const KeypointSet cached = read_keypoint_file(dir.file("kp/validation.kpt"));
  for (const KeypointSample& s : cached.samples()) {
    ASSERT_EQ(s.down_left.size(), 3U) << s.id;
    EXPECT_NEAR(Eigen::Map<const Eigen::Vector3f>(s.down_left.data()).norm(), 1.0F, 1e-5F);
  }
  test::run_subcommand(
      add_train_command,
      {"train", "--config", config, "--data", data.file("data"), "--out", dir.file("run"), "--set",
       "model.lifter.gravity_input=true", "--set", "model.lifter.height_input=true"});
  // Validation scores it told nothing and told everything, and chooses on their mean.
  const auto validations =
      loss_log_records(dir.file("run/loss_log.jsonl"), "validation_camera_only_mm");
  ASSERT_EQ(validations.size(), 3U);
  for (const auto& v : validations) {
    EXPECT_NEAR(v["validation_mpjpe_mm"].get<double>(),
                0.5 * (v["validation_camera_only_mm"].get<double>() +
                       v["validation_with_context_mm"].get<double>()),
                1e-6);
  }
  EXPECT_LT(validations.back()["validation_camera_only_mm"].get<double>(),
            0.8 * validations.front()["validation_camera_only_mm"].get<double>());
  EXPECT_LT(validations.back()["validation_with_context_mm"].get<double>(),
            0.8 * validations.front()["validation_with_context_mm"].get<double>());

  model::PoseEstimatorConfig ec;
  ec.checkpoint = dir.file("run/model.ckpt");
  ec.threads = 1;
  ec.warmup_runs = 0;
  model::PoseEstimator estimator(ec);
  EXPECT_TRUE(estimator.reads_gravity());
  EXPECT_TRUE(estimator.reads_height());
  const std::vector<float> input(estimator.floats_per_pair(), 0.1F);
  model::LifterContext told;
  told.down_left = Eigen::Vector3f(0.0F, 0.5F, 0.5F).normalized();
  told.height_m = 1.9F;
  const model::PoseEstimate with = estimator.estimate(input.data(), false, std::nullopt, told);
  const model::PoseEstimate without = estimator.estimate(input.data());
  double difference = 0.0;
  for (size_t k = 0; k < with.joints_m.size(); ++k) {
    ASSERT_TRUE(std::isfinite(with.joints_m[k]));
    difference += static_cast<double>(std::abs(with.joints_m[k] - without.joints_m[k]));
  }
  EXPECT_GT(difference, 1e-3);  // it reads what it is told
  // Batches take one context per pair, or none.
  const std::vector<float> two(2 * estimator.floats_per_pair(), 0.1F);
  const auto batch = estimator.estimate_batch(two.data(), 2, false, {told, {}});
  for (size_t k = 0; k < with.joints_m.size(); ++k) {
    EXPECT_NEAR(batch[0].joints_m[k], with.joints_m[k], 1e-5);
    EXPECT_NEAR(batch[1].joints_m[k], without.joints_m[k], 1e-5);
  }
  EXPECT_THROW((void)estimator.estimate_batch(two.data(), 2, false, {told}), std::invalid_argument);
}

TEST(LifterTraining, AConfigWithoutTheLifterOrDataIsRefusedNamingTheKey) {
  test::TempDir dir;
  const std::string config = dir.write(
      "bad.yaml", "model: {preset: lite}\ntrain: {stages: lifter, init_checkpoint: x.ckpt}\n");
  try {
    test::run_subcommand(add_train_command,
                         {"train", "--config", config, "--out", dir.file("run")});
    FAIL() << "accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("lifter"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::app
