// `ego3dpose train` applies --data and --set on top of its config file: the run's config.json
// shows the overridden values, --data makes the set a dataset at that folder, and a dataset
// config without a folder says to pass --data.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/config_reader.hpp>

#include "commands.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

void run_cli(const std::vector<std::string>& args) {
  test::run_subcommand(add_train_command, args);
}

// One step per stage of the lite preset on 64-pixel blobs: seconds.
const char* kTinyConfig =
    "model: {preset: lite, image_size: 64}\n"
    "train:\n"
    "  batch_size: 2\n"
    "  threads: 1\n"
    "  stage1: {niter: 1, niter_decay: 0, max_steps: 1, auto_restart: false}\n"
    "  stage2: {optimizer: adam, niter: 1, niter_decay: 0, max_steps: 1}\n"
    "data: {kind: blobs, train: {count: 4}}\n";

std::string error_of(const std::vector<std::string>& argv) {
  try {
    run_cli(argv);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Train, SetOverridesTheConfigFile) {
  test::TempDir dir;
  const std::string config = dir.write("tiny.yaml", kTinyConfig);
  const std::string out = dir.file("run");
  ASSERT_NO_THROW(run_cli({"train", "--config", config, "--out", out, "--set",
                           "train.stage2.schedule=cosine", "--set", "losses.cos_sim=-0.002",
                           "--set", "train.loader_threads=0", "--set", "train.batch_size=4"}));
  std::ifstream in(dir.path() / "run" / "config.json");
  const nlohmann::json written = nlohmann::json::parse(in);
  EXPECT_EQ(written["train"]["stage2"]["schedule"], "cosine");
  EXPECT_EQ(written["train"]["loader_threads"], 0);
  EXPECT_EQ(written["train"]["batch_size"], 4);
  EXPECT_DOUBLE_EQ(written["losses"]["cos_sim"].get<double>(), -0.002);
  EXPECT_EQ(written["train"]["stage1"]["max_steps"], 1);  // the file's own values stay
}

TEST(Train, DataNamesTheDatasetFolder) {
  test::TempDir dir;
  const std::string config = dir.write("tiny.yaml", kTinyConfig);
  // --data turns the blobs config into a dataset at that folder (here without split files).
  const std::string empty = dir.file("empty");
  std::filesystem::create_directories(empty);
  const std::string e =
      error_of({"train", "--config", config, "--out", dir.file("a"), "--data", empty});
  EXPECT_NE(e.find(empty + "/train.txt"), std::string::npos) << e;

  // A dataset config names no folder: the error says how to give one.
  const std::string dataset = dir.write("dataset.yaml", "data: {kind: dataset}\n");
  const std::string missing = error_of({"train", "--config", dataset, "--out", dir.file("b")});
  EXPECT_NE(missing.find("data.root"), std::string::npos) << missing;
  EXPECT_NE(missing.find("--data"), std::string::npos) << missing;

  const std::string bad =
      error_of({"train", "--config", config, "--out", dir.file("c"), "--set", "train.batch_size"});
  EXPECT_NE(bad.find("KEY=VALUE"), std::string::npos) << bad;
}

TEST(Train, Stage1AloneOfALifterModelContinuesFromWeightsNamedBesideTheConfig) {
  // The shipped recipe's stage-1 continuation (config/train/stage1-subpixel.yaml): a lifter
  // variant trained in stage 1 only, from a checkpoint named relative to the config file. It
  // once crashed after training ("Accessing empty ModuleHolder") scoring a pose path that a
  // stage-1 run does not have.
  test::TempDir dir;
  const std::string stage1_only =
      "model: {preset: lite, image_size: 64, heatmap: {subpixel_targets: true},\n"
      "        lifter: {enabled: true}}\n"
      "train:\n"
      "  stages: stage1\n"
      "  batch_size: 2\n"
      "  threads: 1\n"
      "  stage1: {niter: 1, niter_decay: 0, max_steps: 1, auto_restart: false}\n"
      "data: {kind: blobs, train: {count: 4}, validation: {count: 2}}\n";
  ASSERT_NO_THROW(run_cli(
      {"train", "--config", dir.write("first.yaml", stage1_only), "--out", dir.file("first")}));
  ASSERT_TRUE(std::filesystem::exists(dir.path() / "first" / "stage1.ckpt"));
  std::filesystem::create_directories(dir.path() / "configs");
  const std::string again = dir.write("configs/again.yaml", stage1_only);
  ASSERT_NO_THROW(run_cli({"train", "--config", again, "--out", dir.file("again"), "--set",
                           "train.init_checkpoint=../first/stage1.ckpt"}));
  std::ifstream in(dir.path() / "again" / "config.json");
  const nlohmann::json written = nlohmann::json::parse(in);
  EXPECT_EQ(written["train"]["init_checkpoint"], dir.file("first/stage1.ckpt"));
  EXPECT_EQ(written["model"]["heatmap"]["subpixel_targets"], true);
}

TEST(Train, EgoGlassTrainsEndToEndAndIsScored) {
  // The paper's Table 1 baseline from the command line: one stage, the pose scored on
  // validation like a two-stage model's, the model file marked end_to_end.
  test::TempDir dir;
  const std::string config = dir.write(
      "egoglass.yaml",
      "model: {preset: lite, variant: egoglass, image_size: 64, heatmap: {decoder_batchnorm: "
      "true}}\n"
      "train:\n"
      "  batch_size: 2\n"
      "  threads: 1\n"
      "  channels_last: true\n"
      "  stage1: {niter: 1, niter_decay: 0, max_steps: 2, auto_restart: false}\n"
      "data: {kind: blobs, train: {count: 4}, validation: {count: 2}}\n");
  testing::internal::CaptureStdout();
  ASSERT_NO_THROW(run_cli({"train", "--config", config, "--out", dir.file("run")}));
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("end to end: 2 steps"), std::string::npos) << out;
  EXPECT_NE(out.find("validation MPJPE"), std::string::npos) << out;
  std::ifstream in(dir.path() / "run" / "config.json");
  const nlohmann::json written = nlohmann::json::parse(in);
  EXPECT_EQ(written["model"]["variant"], "egoglass");
  EXPECT_EQ(written["model"]["shared_heatmap_net"], false);  // the lite preset's, overridden
  EXPECT_EQ(written["model"]["egoglass"]["body_part_stages"], 1);
  EXPECT_EQ(written["train"]["channels_last"], true);
  // One stage only: asking for stage 2 alone is refused, naming the key.
  const std::string e = error_of(
      {"train", "--config", config, "--out", dir.file("staged"), "--set", "train.stages=stage2"});
  EXPECT_NE(e.find("train.stages"), std::string::npos) << e;
}

}  // namespace
}  // namespace ego3dpose::app
