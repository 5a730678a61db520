// The pipeline's steady state allocates nothing per frame: frames come from a pool, the input
// tensor and PoseFrames are reused, the hand-off is a preallocated triple buffer.
// Checked by counting every operator new in this process while frames flow.
#include <gtest/gtest.h>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

#include "support/count_allocations.hpp"
#include "support/frame_sources.hpp"

namespace ego3dpose::pipeline {
namespace {

using namespace std::chrono_literals;

class SumModel final : public PoseModel {
 public:
  void estimate(const float* input, PoseFrame& out) override {
    out.joints_m[0] = input[0] + input[100];
    out.valid = true;
  }
};

class LatestSink final : public PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>& pose) override { last = pose; }
  void publish_status(const PipelineStatus&) override {}
  std::shared_ptr<const PoseFrame> last;
};

TEST(PipelineAllocations, SteadyStateAllocatesNothingPerFrame) {
  const StereoRig rig = test::square_rig(64);
  preproc::PreprocConfig pc;
  pc.output_size = 32;
  preproc::StereoPreprocessor pre(rig, pc);
  test::PooledSource source(64);
  SumModel model;
  LatestSink sink;
  PipelineConfig config;
  config.status_period_ms = 60000;  // reports (once a second in the daemon) are not per frame
  Pipeline pipeline(source, pre, model, {&sink}, config);
  for (int i = 0; i < 50; ++i) ASSERT_EQ(pipeline.step(10ms), Pipeline::StepResult::kPose);  // warm-up
  test::g_counting = true;
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(pipeline.step(10ms), Pipeline::StepResult::kPose);
  test::g_counting = false;
  EXPECT_EQ(test::g_allocations.load(), 0u);
  EXPECT_EQ(sink.last->sequence, 1049u);
}

}  // namespace
}  // namespace ego3dpose::pipeline
