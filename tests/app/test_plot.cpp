// `ego3dpose plot-loss`: one logged term of one stage, so that runs whose stage 2 started from
// another run's stage 1 line up; a term no record has is an error naming the log.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "commands.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

void run_cli(const std::vector<std::string>& args) {
  test::run_subcommand(add_plot_command, args);
}

const char* kTwoStages = R"({"stage":"stage1","step":10,"total":0.002,"heatmap_left":0.001})"
                         "\n"
                         R"({"stage":"stage2","step":5,"total":1.5,"mpjpe":1.4})"
                         "\n"
                         R"({"stage":"stage2","step":10,"total":1.2,"mpjpe":1.1})"
                         "\n";
const char* kStage2Only = R"({"stage":"stage2","step":5,"total":1.6,"mpjpe":1.5})"
                          "\n"
                          R"({"stage":"stage2","step":10,"total":1.3,"mpjpe":1.2})"
                          "\n";

TEST(PlotLoss, OneTermOfOneStage) {
  test::TempDir dir;
  const std::string both = dir.write("both.jsonl", kTwoStages);
  const std::string second = dir.write("second.jsonl", kStage2Only);
  const std::string png = dir.file("mpjpe.png");
  ASSERT_NO_THROW(run_cli({"plot-loss", "--log", both, "--log", second, "--label", "a", "--label",
                           "b", "--term", "mpjpe", "--stage", "stage2", "--out", png}));
  EXPECT_GT(std::filesystem::file_size(png), 1000U);
  ASSERT_NO_THROW(run_cli({"plot-loss", "--log", both, "--out", dir.file("total.png")}));
  EXPECT_TRUE(std::filesystem::exists(dir.file("total.png")));
}

TEST(PlotLoss, ATermNoRecordHasNamesTheLog) {
  test::TempDir dir;
  const std::string second = dir.write("second.jsonl", kStage2Only);
  try {
    run_cli({"plot-loss", "--log", second, "--term", "rot", "--out", dir.file("x.png")});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("second.jsonl"), std::string::npos) << what;
    EXPECT_NE(what.find("'rot'"), std::string::npos) << what;
  }
  try {
    run_cli({"plot-loss", "--log", second, "--stage", "stage1", "--out", dir.file("y.png")});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("stage 'stage1'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::app
