// `ego3dpose synth --rig FILE` renders a synth config's motion, subjects and splits through another
// rig: the same dataset as a copy of the config whose `rig:` names that file, image for image.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/rig.hpp>

#include "commands.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> images(const fs::path& root) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.path().extension() == ".png" && e.path().filename() != "contact_sheet.png") {
      out.push_back(fs::relative(e.path(), root));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(SynthRig, RendersTheConfigsDatasetThroughAnotherRig) {
  test::TempDir dir;
  const std::string source = EGO3DPOSE_SOURCE_DIR;
  const std::string by_option = dir.file("by-option");
  const std::string by_config = dir.file("by-config");
  test::run_subcommand(add_synth_command,
                       {"synth", "--config", source + "/config/synth/benchmark.yaml", "--rig",
                        source + "/config/rigs/helmet-kb-1024.yaml", "--out", by_option, "--frames",
                        "40", "--seed", "3"});
  test::run_subcommand(add_synth_command,
                       {"synth", "--config", source + "/config/synth/benchmark-helmet.yaml",
                        "--out", by_config, "--frames", "40", "--seed", "3"});
  EXPECT_EQ(load_rig(by_option + "/rig.yaml").name, "helmet-kb-1024-256");
  EXPECT_NEAR(load_rig(by_option + "/rig.yaml").baseline_m(), 0.13, 1e-9);
  const auto files = images(by_option);
  ASSERT_EQ(files, images(by_config));
  ASSERT_FALSE(files.empty());
  for (const auto& f : {files.front(), files.back()}) {
    const cv::Mat a = cv::imread((fs::path(by_option) / f).string());
    const cv::Mat b = cv::imread((fs::path(by_config) / f).string());
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << f;
  }
}

}  // namespace
}  // namespace ego3dpose::app
