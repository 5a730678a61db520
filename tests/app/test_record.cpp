// `ego3dpose record` writes what a source delivers as a sequence that replays: recording the
// live synthetic source and reading the result back gives the same frames and cameras.
#include <CLI/CLI.hpp>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/data/euroc.hpp>

#include "commands.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

TEST(Record, SyntheticSourceToAReplayableSequence) {
  test::TempDir dir;
  const std::string config = dir.write(
      "c.yaml", "rig: " + std::string(EGO3DPOSE_SOURCE_DIR) +
                    "/config/rigs/glasses-kb-1024.yaml\n"
                    "capture: {source: synthetic}\n"
                    "synthetic: {rate_hz: 0, seed: 5}\n"
                    "model: {checkpoint: unused.ckpt}\n");
  const std::string out = dir.file("take");
  CLI::App app;
  add_record_command(app);
  std::vector<std::string> argv = {"ego3dpose", "record", "--config", config,
                                   "--out", out, "--frames", "6"};
  std::vector<char*> raw;
  for (auto& a : argv) raw.push_back(a.data());
  ASSERT_NO_THROW(app.parse(static_cast<int>(raw.size()), raw.data()));

  const data::EurocSequence seq = data::read_euroc(out);
  ASSERT_EQ(seq.timestamps_ns.size(), 6u);
  EXPECT_EQ(seq.unpaired, 0u);
  for (size_t i = 1; i < seq.timestamps_ns.size(); ++i) {
    EXPECT_GT(seq.timestamps_ns[i], seq.timestamps_ns[i - 1]);
  }
  // The synthetic source renders at the network's input size through the preprocessed cameras.
  EXPECT_EQ(seq.rig.left->width(), 256);
  const cv::Mat left = cv::imread(seq.image_paths[0][3]);
  ASSERT_FALSE(left.empty());
  EXPECT_EQ(left.cols, 256);
  EXPECT_GT(cv::mean(left)[0] + cv::mean(left)[1] + cv::mean(left)[2], 30.0);  // a scene, not black
}

}  // namespace
}  // namespace ego3dpose::app
