// `ego3dpose eval` takes its settings from its options with --set on top: the shipped model is
// scored on a two-frame dataset whose split and rig come from --set, and a missing dataset folder
// says to pass --data.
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

// Two 256-pixel frames in our layout, listed as the "validation" split; no rig.yaml.
void write_dataset(const fs::path& root) {
  const std::string rel = "room/S1/020/walk";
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
      jr.pts3d[0] = Eigen::Vector3d(0.02 * k + 0.01 * f, 0.1 * k, 0.3);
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
  data::write_split(root.string(), "validation", {rel});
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
  // data.rig is read: one that is not there is an error naming it.
  try {
    run_cli({"eval", "--model", model, "--data", dir.file("data"), "--set", "data.split=validation",
             "--set", "estimator.warmup_runs=0", "--set", "data.rig=" + dir.file("none.yaml")});
    ADD_FAILURE() << "evaluated with a rig file that does not exist";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("none.yaml"), std::string::npos) << e.what();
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
