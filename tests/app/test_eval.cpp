// `ego3dpose eval` takes its settings from its options with --set on top: the shipped model is
// scored on a two-frame dataset whose split and rig come from --set (and sets the joint errors it
// states beside the measured ones), and a missing dataset folder says to pass --data.
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "commands.hpp"
#include "support/cli.hpp"
#include "support/frame_sources.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;

void run_cli(const std::vector<std::string>& args) {
  test::run_subcommand(add_eval_command, args);
}

// Two 256-pixel frames in our layout, listed as the `split` split; no rig.yaml. `spread` scales
// the joints' layout (another pose).
void write_dataset(const fs::path& root, const std::string& split = "validation",
                   double spread = 1.0) {
  const std::string rel = "room/S1/020/walk_" + split;
  const fs::path seq = root / rel;
  for (const char* d :
       {"json", "fisheye_final_image/camera_left", "fisheye_final_image/camera_right"})
    fs::create_directories(seq / d);
  for (int f = 0; f < 2; ++f) {
    data::FrameRecord r;
    r.image_width = r.image_height = 256;
    r.unrealego_category = "020";
    int k = 0;
    for (const auto& j : unrealego_skeleton().joints()) {
      data::JointRecord jr;
      jr.pts3d[0] = Eigen::Vector3d(spread * 0.02 * k + 0.01 * f, spread * 0.1 * k, 0.3);
      jr.pts3d[1] = jr.pts3d[0] - Eigen::Vector3d(0.1, 0, 0);
      jr.pts2d[0] = Eigen::Vector2d(40.0 + 10 * k, 60.0 + 5 * k);
      jr.pts2d[1] = jr.pts2d[0] - Eigen::Vector2d(8, 0);
      r.joints[j.name] = jr;
      ++k;
    }
    r.joints["pelvis"] = data::JointRecord{};
    const std::string stem = "frame_" + std::to_string(f);
    data::write_frame_json((seq / "json" / (stem + ".json")).string(), r);
    const cv::Mat img(256, 256, CV_8UC3, cv::Scalar(20 * f, 60, 90));
    for (const char* eye : {"camera_left", "camera_right"})
      cv::imwrite((seq / "fisheye_final_image" / eye / (stem + ".png")).string(), img);
  }
  data::write_split(root.string(), split, {rel});
}

TEST(Eval, SetOverridesTheOptions) {
  test::TempDir dir;
  write_dataset(dir.path() / "data");
  const std::string model = std::string(EGO3DPOSE_SOURCE_DIR) + "/models/ego3dpose-lite.ckpt";
  const std::string json = dir.file("result.json");
  // The rig of the stored 256-pixel images, given with --set (the dataset has no rig.yaml).
  StereoRig rig = test::square_rig(256);
  rig.name = "test-256";
  save_rig(rig, dir.file("rig.yaml"));
  ASSERT_NO_THROW(
      run_cli({"eval", "--model", model, "--data", dir.file("data"), "--json", json, "--threads",
               "1", "--set", "data.split=validation", "--set", "estimator.warmup_runs=0", "--set",
               "batch=1", "--set", "data.rig=" + dir.file("rig.yaml")}));
  std::ifstream in(json);
  const nlohmann::json result = nlohmann::json::parse(in);
  EXPECT_EQ(result["split"], "validation");
  EXPECT_EQ(result["overall"]["frames"], 2);
  EXPECT_GT(result["overall"]["mpjpe_mm"].get<double>(), 0.0);
  // The shipped model states each joint's error; eval sets what it states beside what it
  // measured, by decile of the stated error.
  ASSERT_TRUE(result.contains("stated_joint_errors")) << result.dump();
  const auto& stated = result["stated_joint_errors"];
  ASSERT_EQ(stated["deciles"].size(), 10U);  // 2 frames × 16 joints
  for (const auto& d : stated["deciles"])
    EXPECT_GT(d["stated_mm"].get<double>(), 0.0);
  EXPECT_GE(stated["mean_confidence"].get<double>(), 0.0);
  EXPECT_LE(stated["mean_confidence"].get<double>(), 1.0);
  // data.rig is read: one that is not there is an error naming it.
  try {
    run_cli({"eval", "--model", model, "--data", dir.file("data"), "--set", "data.split=validation",
             "--set", "estimator.warmup_runs=0", "--set", "data.rig=" + dir.file("none.yaml")});
    ADD_FAILURE() << "evaluated with a rig file that does not exist";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("none.yaml"), std::string::npos) << e.what();
  }
}

TEST(Eval, SeveralSplitsAreScoredSideBySideWithTheirRatio) {
  test::TempDir dir;
  write_dataset(dir.path() / "data", "test", 1.0);
  write_dataset(dir.path() / "data", "unseen", 1.6);  // another pose: another error
  const std::string model = std::string(EGO3DPOSE_SOURCE_DIR) + "/models/ego3dpose-lite.ckpt";
  StereoRig rig = test::square_rig(256);
  rig.name = "test-256";
  save_rig(rig, dir.file("rig.yaml"));
  const std::vector<std::string> common = {"--model",   model,
                                           "--data",    dir.file("data"),
                                           "--threads", "1",
                                           "--set",     "estimator.warmup_runs=0",
                                           "--set",     "data.rig=" + dir.file("rig.yaml")};
  auto with = [&](std::vector<std::string> args) {
    args.insert(args.begin(), "eval");
    args.insert(args.end(), common.begin(), common.end());
    return args;
  };
  const std::string json = dir.file("both.json");
  ASSERT_NO_THROW(run_cli(with({"--split", "test,unseen", "--json", json})));
  std::ifstream in(json);
  const nlohmann::json both = nlohmann::json::parse(in);
  EXPECT_EQ(both["split"], "test,unseen");
  ASSERT_TRUE(both["splits"].contains("test") && both["splits"].contains("unseen"));
  const double test_mm = both["splits"]["test"]["overall"]["mpjpe_mm"].get<double>();
  const double unseen_mm = both["splits"]["unseen"]["overall"]["mpjpe_mm"].get<double>();
  EXPECT_EQ(both["splits"]["unseen"]["overall"]["frames"], 2);
  EXPECT_NE(test_mm, unseen_mm);
  EXPECT_NEAR(both["mpjpe_ratio_to_test"]["unseen"].get<double>(), unseen_mm / test_mm, 1e-9);
  // Each split's figures are those of a run on that split alone.
  const std::string alone = dir.file("unseen.json");
  ASSERT_NO_THROW(run_cli(with({"--split", "unseen", "--json", alone})));
  std::ifstream in_alone(alone);
  EXPECT_NEAR(nlohmann::json::parse(in_alone)["overall"]["mpjpe_mm"].get<double>(), unseen_mm,
              1e-9);
  for (const char* bad : {"test,test", "test,,unseen"}) {
    try {
      run_cli(with({"--split", bad}));
      ADD_FAILURE() << "evaluated --split " << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("data.split"), std::string::npos) << e.what();
    }
  }
}

TEST(Eval, AMissingDatasetFolderSaysToPassData) {
  const std::string model = std::string(EGO3DPOSE_SOURCE_DIR) + "/models/ego3dpose-lite.ckpt";
  try {
    run_cli({"eval", "--model", model, "--set", "estimator.warmup_runs=0"});
    FAIL() << "evaluated without a dataset";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("data.root"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--data"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::app
