// `ego3dpose calibrate`: rendered views of a target through a known rig calibrate back to that
// rig, from a folder and live through the daemon's own frame source (a replayed folder here);
// the rig file it writes loads; a printable board is written at the stated scale; folders with an
// unpaired or wrongly sized image are refused naming the file.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/rig.hpp>

#include "commands.hpp"
#include "support/calibration_views.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kCharuco = {"--target",    "charuco", "--squares",   "8x6",
                                           "--square-mm", "35",      "--marker-mm", "26"};

std::vector<std::string> with_target(std::vector<std::string> args) {
  args.insert(args.end(), kCharuco.begin(), kCharuco.end());
  return args;
}

// A 512-px, 190° rig file and views of the target rendered through it.
struct RenderedFolder {
  test::TempDir dir;
  std::string rig_file = dir.file("truth.yaml");
  std::string views = dir.file("views");
  StereoRig truth = test::make_test_rig(512, 190.0, 0.11, 40.0, 2.0);
  RenderedFolder() {
    save_rig(truth, rig_file);
    test::run_subcommand(add_calibrate_command,
                         with_target({"calibrate", "render", "--rig", rig_file, "--out", views,
                                      "--views", "16", "--seed", "3", "--max-angle-deg", "80",
                                      "--min-distance", "0.22", "--max-distance", "0.4"}));
  }
};

void expect_close_rigs(const StereoRig& truth, const StereoRig& calibrated) {
  for (const auto& [t, c] : {std::pair{truth.left.get(), calibrated.left.get()},
                             std::pair{truth.right.get(), calibrated.right.get()}}) {
    const auto& tp = dynamic_cast<const KannalaBrandtCamera&>(*t).params();
    const auto& cp = dynamic_cast<const KannalaBrandtCamera&>(*c).params();
    EXPECT_NEAR(cp.fx, tp.fx, 0.005 * tp.fx);
    EXPECT_NEAR(cp.cx, tp.cx, 1.0);
    EXPECT_NEAR(cp.cy, tp.cy, 1.0);
  }
  EXPECT_NEAR(calibrated.baseline_m(), truth.baseline_m(), 0.001);
  const double rotation_error =
      Eigen::AngleAxisd(calibrated.T_left_from_right().linear().transpose() *
                        truth.T_left_from_right().linear())
          .angle();
  EXPECT_LT(rotation_error, 0.2 * M_PI / 180.0);
}

TEST(Calibrate, RenderedViewsOfAKnownRigCalibrateBackToIt) {
  RenderedFolder folder;
  const std::string out = folder.dir.file("mine.yaml");
  test::run_subcommand(add_calibrate_command,
                       with_target({"calibrate", "images", "--images", folder.views, "--out", out,
                                    "--pitch-deg", "40"}));
  const StereoRig calibrated = load_rig(out);
  EXPECT_EQ(calibrated.name, "mine");
  expect_close_rigs(folder.truth, calibrated);
  EXPECT_TRUE(fs::exists(folder.dir.file("mine-report.png")));
  EXPECT_FALSE(cv::imread(folder.dir.file("mine-report.png")).empty());
}

TEST(Calibrate, LiveCapturesViewsThroughTheDaemonsSourceAndCalibrates) {
  RenderedFolder folder;
  const std::string config = folder.dir.write(
      "c.yaml", "rig: " + folder.rig_file + "\ncapture: {source: replay_folder, replay: {path: " +
                    folder.views + ", rate: 0, loop: false}}\nmodel: {checkpoint: unused.ckpt}\n");
  const std::string saved = folder.dir.file("captured");
  const std::string out = folder.dir.file("live.yaml");
  test::run_subcommand(add_calibrate_command,
                       with_target({"calibrate", "live", "--config", config, "--save", saved,
                                    "--views", "40", "--interval", "0", "--out", out}));
  // Views that add no coverage were skipped; the rest were kept for `calibrate images`.
  const auto kept =
      std::distance(fs::directory_iterator(fs::path(saved) / "left"), fs::directory_iterator());
  EXPECT_GE(kept, 6);
  EXPECT_LE(kept, 16);
  expect_close_rigs(folder.truth, load_rig(out));
}

TEST(Calibrate, FoldersWithAnUnpairedOrWronglySizedImageAreRefusedNamingTheFile) {
  test::TempDir dir;
  const fs::path views = dir.file("views");
  fs::create_directories(views / "left");
  fs::create_directories(views / "right");
  const cv::Mat image(240, 320, CV_8UC1, cv::Scalar(120));
  cv::imwrite((views / "left" / "a.png").string(), image);
  cv::imwrite((views / "right" / "a.png").string(), image);
  cv::imwrite((views / "left" / "b.png").string(), image);
  auto failure = [&] {
    try {
      test::run_subcommand(add_calibrate_command,
                           with_target({"calibrate", "images", "--images", views.string(), "--out",
                                        dir.file("x.yaml")}));
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(failure().find("b.png has no partner"), std::string::npos) << failure();
  cv::imwrite((views / "right" / "b.png").string(), cv::Mat(200, 320, CV_8UC1, cv::Scalar(120)));
  EXPECT_NE(failure().find("b.png is 320x200"), std::string::npos) << failure();
  EXPECT_FALSE(fs::exists(dir.file("x.yaml")));
}

TEST(Calibrate, BoardIsWrittenAtThePrintersScale) {
  test::TempDir dir;
  const std::string out = dir.file("board.png");
  test::run_subcommand(add_calibrate_command, {"calibrate", "board", "--out", out, "--squares",
                                               "9x6", "--square-mm", "25.4", "--dpi", "100"});
  const cv::Mat board = cv::imread(out, cv::IMREAD_GRAYSCALE);
  // 9 × 6 squares of one inch plus a one-square margin, at 100 dots per inch.
  EXPECT_EQ(board.cols, 11 * 100);
  EXPECT_EQ(board.rows, 8 * 100);
  EXPECT_THROW(test::run_subcommand(add_calibrate_command,
                                    {"calibrate", "board", "--out", out, "--squares", "nine"}),
               std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::app
