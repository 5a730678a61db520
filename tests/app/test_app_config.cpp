#include <filesystem>

#include <gtest/gtest.h>

#include <ego3dpose/core/config_reader.hpp>

#include "app_config.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

const std::string kSource = EGO3DPOSE_SOURCE_DIR;

TEST(AppConfig, ShippedConfigLoadsAndNamesAnExistingRig) {
  const AppConfig config = load_app_config(kSource + "/config/ego3dpose.yaml");
  EXPECT_EQ(config.rig, kSource + "/config/rigs/glasses-kb-1024.yaml");
  EXPECT_EQ(config.preproc.output_size, 256);
  EXPECT_EQ(config.logging.level, "info");
  // The printed config has every section.
  const YAML::Node printed = config.to_yaml();
  EXPECT_EQ(printed["preproc"]["interpolation"].as<std::string>(), "area");
  EXPECT_EQ(printed["preproc"]["mean"].size(), 3u);
}

std::string load_error(const std::string& text) {
  test::TempDir dir;
  try {
    const std::string rig = text.find("rig:") == std::string::npos
                                ? "rig: " + kSource + "/config/rigs/glasses-kb-1024.yaml\n"
                                : "";
    load_app_config(dir.write("ego3dpose.yaml", rig + text));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(AppConfig, BadValuesNameTheKey) {
  EXPECT_NE(load_error("preproc:\n  output_size: 8\n").find("preproc.output_size must be between"),
            std::string::npos);
  EXPECT_NE(load_error("preproc:\n  interpolation: cubic\n")
                .find("preproc.interpolation must be area or linear, got 'cubic'"),
            std::string::npos);
  EXPECT_NE(load_error("rig: nowhere.yaml\n").find("rig names a rig file that does not exist"),
            std::string::npos);
  EXPECT_NE(load_error("logging: [1, 2]\n").find("logging must be a mapping"), std::string::npos);
}

// The model section is read before the wearer's, and needs a checkpoint named.
const std::string kModel = "model: {checkpoint: model.ckpt}\n";

TEST(AppConfig, TheImuMountMustBeARotation) {
  test::TempDir dir;
  const std::string rig = "rig: " + kSource + "/config/rigs/glasses-kb-1024.yaml\n" + kModel;
  const AppConfig turned = load_app_config(
      dir.write("ego3dpose.yaml",
                rig + "wearer: {imu: bmi160, imu_rotation: [0, 0, 1, 1, 0, 0, 0, 1, 0]}\n"));
  EXPECT_EQ(turned.wearer.imu, "bmi160");
  EXPECT_EQ(turned.wearer.imu_rotation[2], 1.0);
  EXPECT_EQ(turned.wearer.imu_rotation[3], 1.0);
  EXPECT_NE(load_error(kModel + "wearer: {imu_rotation: [1, 0, 0, 0, 1, 0, 0, 0, -1]}\n")
                .find("wearer.imu_rotation is not a rotation"),
            std::string::npos)
      << "a mirrored mount";
  EXPECT_NE(load_error(kModel + "wearer: {imu_rotation: [2, 0, 0, 0, 1, 0, 0, 0, 1]}\n")
                .find("wearer.imu_rotation is not a rotation"),
            std::string::npos);
  EXPECT_NE(load_error(kModel + "wearer: {imu_rotation: [1, 0, 0]}\n").find("must be 9 numbers"),
            std::string::npos);
  EXPECT_NE(load_error(kModel + "wearer: {imu: /dev/iio:device0}\n")
                .find("wearer.imu must be auto, none"),
            std::string::npos);
  EXPECT_NE(
      load_error(kModel + "wearer: {imu_rate_hz: 5}\n").find("wearer.imu_rate_hz must be between"),
      std::string::npos);
}

TEST(AppConfig, RelativePathsResolveBesideTheConfigThenItsFolderThenTheWorkingFolder) {
  test::TempDir dir;
  std::filesystem::create_directories(dir.path() / "config" / "train");
  const std::string config = dir.write("config/train/x.yaml", "");
  dir.write("config/train/beside.ckpt", "");
  dir.write("config/above.ckpt", "");
  dir.write("cwd.ckpt", "");
  EXPECT_EQ(resolve_config_path(config, "beside.ckpt"), dir.file("config/train/beside.ckpt"));
  EXPECT_EQ(resolve_config_path(config, "above.ckpt"), dir.file("config/above.ckpt"));
  EXPECT_EQ(resolve_config_path(config, "/abs/olute.ckpt"), "/abs/olute.ckpt");
  // Neither beside nor above: relative to the working folder if it is there (a --set override).
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir.path());
  EXPECT_EQ(resolve_config_path(config, "cwd.ckpt"), "cwd.ckpt");
  EXPECT_EQ(resolve_config_path(config, "missing.ckpt"), dir.file("config/train/missing.ckpt"));
  std::filesystem::current_path(cwd);
}

}  // namespace
}  // namespace ego3dpose::app
