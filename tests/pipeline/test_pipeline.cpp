#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/capture/mjpeg.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

#include "support/frame_sources.hpp"
#include "support/log_capture.hpp"

namespace ego3dpose::pipeline {
namespace {

using namespace std::chrono_literals;

// A recorded sequence held in memory: hand-made, timestamped stereo frames, then end of stream.
// Frames whose size is wrong or that come after a "no signal" mark exercise those paths.
class ScriptedSource final : public capture::FrameSource {
 public:
  struct Item {
    capture::FrameStatus status = capture::FrameStatus::kOk;
    int brightness = 0;
    int64_t timestamp_ns = 0;
    cv::Size size{64, 64};
  };
  explicit ScriptedSource(std::vector<Item> items) : items_(items.begin(), items.end()) {}
  // Runs on the capture thread just before a "no signal" item is returned.
  std::function<void()> before_no_signal;

  capture::StartResult start() override { return {}; }
  capture::NextResult next(std::chrono::nanoseconds) override {
    capture::NextResult r;
    if (items_.empty()) {
      r.status = capture::FrameStatus::kEndOfStream;
      return r;
    }
    const Item item = items_.front();
    items_.pop_front();
    r.status = item.status;
    if (item.status == capture::FrameStatus::kNoSignal && before_no_signal) before_no_signal();
    if (item.status == capture::FrameStatus::kOk) {
      r.frame.left = cv::Mat(item.size, CV_8UC3, cv::Scalar::all(item.brightness));
      r.frame.right = cv::Mat(item.size, CV_8UC3, cv::Scalar::all(255 - item.brightness));
      r.frame.timestamp_ns = item.timestamp_ns;
      r.frame.sequence = sequence_++;
    } else {
      r.message = "scripted";
    }
    return r;
  }
  void stop() override {}
  capture::DropCounters counters() const override { return {}; }
  std::string describe() const override { return "scripted"; }

 private:
  std::deque<Item> items_;
  uint64_t sequence_ = 0;
};

// A stand-in for the network whose output is a known function of the input, so a test can
// tell which frame a pose came from: joint 0 x = mean of the left image's first float.
class InputEchoModel final : public PoseModel {
 public:
  void estimate(const float* input, PoseFrame& out) override {
    out.joints_m.fill(0.0f);
    out.joints_m[0] = input[0];
    out.valid = true;
    out.confidence = 1.0f;
  }
};

class RecordingSink final : public PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>& pose) override {
    std::lock_guard<std::mutex> lock(mutex_);
    poses.push_back(*pose);
    cv_.notify_all();
  }
  void publish_status(const PipelineStatus& status) override {
    std::lock_guard<std::mutex> lock(mutex_);
    statuses.push_back(status);
  }
  size_t status_count() {
    std::lock_guard<std::mutex> lock(mutex_);
    return statuses.size();
  }
  std::vector<PoseFrame> poses;
  std::vector<PipelineStatus> statuses;

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
};

// A viewer's sink: wants a preview of every other frame.
class PreviewSink final : public PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>&) override {}
  void publish_status(const PipelineStatus&) override {}
  bool wants_preview(int64_t capture_ns) override {
    asked.push_back(capture_ns);
    return asked.size() % 2 == 1;
  }
  void publish_preview(const std::shared_ptr<const PreviewFrame>& preview) override {
    previews.push_back(preview);
  }
  std::vector<int64_t> asked;
  std::vector<std::shared_ptr<const PreviewFrame>> previews;
};

// Marks a 2D joint so the preview's copy of them can be checked.
class TwoDJointModel final : public PoseModel {
 public:
  void estimate(const float*, PoseFrame& out) override {
    out.joints_2d_px = PoseFrame::nan_joints_2d();
    out.joints_2d_px[2] = 3.5f;
    out.valid = true;
  }
};

StereoRig small_rig() {
  return test::square_rig(64);
}

preproc::PreprocConfig small_preproc() {
  preproc::PreprocConfig c;
  c.output_size = 16;
  return c;
}

// The threaded pipeline on the small rig, run until the source ends or the pipeline fails.
struct ThreadedRun {
  ThreadedRun(capture::FrameSource& source, PoseModel& model, PoseSink& sink,
              const PipelineConfig& config = {})
      : pre(rig, small_preproc()), pipeline(source, pre, model, {&sink}, config) {
    EXPECT_TRUE(pipeline.start().ok);
    pipeline.wait_until_finished();
    pipeline.stop();
  }
  StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre;
  Pipeline pipeline;
};

float expected_echo(int brightness) {
  return (static_cast<float>(brightness) / 255.0f - 0.485f) / 0.229f;
}

TEST(Pipeline, SteppedModeRunsEveryFrameThroughEveryStageInOrder) {
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 5; ++i)
    items.push_back({capture::FrameStatus::kOk, 40 * i, 1000 + i * 33, {64, 64}});
  ScriptedSource source(items);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  InputEchoModel model;
  RecordingSink sink;
  Pipeline pipeline(source, pre, model, {&sink}, PipelineConfig{});
  int poses = 0;
  while (pipeline.step(10ms) == Pipeline::StepResult::kPose)
    ++poses;
  EXPECT_EQ(poses, 5);
  ASSERT_EQ(sink.poses.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(sink.poses[i].sequence, i);
    EXPECT_EQ(sink.poses[i].times.capture_ns, 1000 + static_cast<int64_t>(i) * 33);
    EXPECT_NEAR(sink.poses[i].joints_m[0], expected_echo(40 * static_cast<int>(i)), 1e-5);
    const auto& t = sink.poses[i].times;
    EXPECT_LE(t.dequeued_ns, t.preprocessed_ns);
    EXPECT_LE(t.preprocessed_ns, t.inferred_ns);
    EXPECT_LE(t.inferred_ns, t.published_ns);
  }
  ASSERT_FALSE(sink.statuses.empty());  // the end of the stream sends a final status
  EXPECT_EQ(sink.statuses.back().state, "finished");
}

TEST(Pipeline, BadFramesAreRejectedAndCountedWithoutStoppingTheStream) {
  ScriptedSource source({{capture::FrameStatus::kOk, 10, 1, {64, 64}},
                         {capture::FrameStatus::kOk, 20, 2, {32, 64}},  // wrong size
                         {capture::FrameStatus::kNoSignal, 0, 0, {}},
                         {capture::FrameStatus::kOk, 30, 3, {64, 64}}});
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  InputEchoModel model;
  RecordingSink sink;
  Pipeline pipeline(source, pre, model, {&sink}, PipelineConfig{});
  std::vector<Pipeline::StepResult> results;
  for (;;) {
    const auto r = pipeline.step(10ms);
    results.push_back(r);
    if (r == Pipeline::StepResult::kEndOfStream) break;
  }
  using R = Pipeline::StepResult;
  EXPECT_EQ(results,
            (std::vector<R>{R::kPose, R::kRejected, R::kNoSignal, R::kPose, R::kEndOfStream}));
  EXPECT_EQ(sink.poses.size(), 2u);
  EXPECT_EQ(pipeline.status().drops.at("wrong_size"), 1u);
}

// A network that throws on chosen calls (a libtorch error, say); echoes the input otherwise.
class ThrowingModel final : public PoseModel {
 public:
  explicit ThrowingModel(std::function<bool(int)> throws_on_call)
      : throws_(std::move(throws_on_call)) {}
  void estimate(const float* input, PoseFrame& out) override {
    if (throws_(calls_++)) throw std::runtime_error("simulated libtorch error");
    echo_.estimate(input, out);
  }

 private:
  std::function<bool(int)> throws_;
  InputEchoModel echo_;
  int calls_ = 0;
};

// A publisher whose enqueue throws on chosen calls (out of memory, say).
class ThrowingSink final : public PoseSink {
 public:
  void publish(const std::shared_ptr<const PoseFrame>& pose) override {
    if (pose->sequence == 1) throw std::bad_alloc();
    ++published;
  }
  void publish_status(const PipelineStatus&) override {}
  int published = 0;
};

// Frames for as long as asked (one per millisecond), then whatever `after` says.
class EndlessSource final : public capture::FrameSource {
 public:
  explicit EndlessSource(std::function<capture::NextResult(uint64_t)> at) : at_(std::move(at)) {}
  capture::StartResult start() override { return {}; }
  capture::NextResult next(std::chrono::nanoseconds) override {
    std::this_thread::sleep_for(1ms);
    return at_(sequence_++);
  }
  void stop() override {}
  capture::DropCounters counters() const override { return {}; }
  std::string describe() const override { return "endless"; }

  static capture::NextResult frame(uint64_t sequence) {
    capture::NextResult r;
    r.status = capture::FrameStatus::kOk;
    r.frame.left = cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(40));
    r.frame.right = cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(80));
    r.frame.timestamp_ns = 1000 + static_cast<int64_t>(sequence);
    r.frame.sequence = sequence;
    return r;
  }

 private:
  std::function<capture::NextResult(uint64_t)> at_;
  uint64_t sequence_ = 0;
};

TEST(Pipeline, AStopIsLoggedOnceAndStillReachesTheSinks) {
  test::LogCapture log("pipeline");
  EndlessSource source(EndlessSource::frame);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  InputEchoModel model;
  RecordingSink sink;
  Pipeline pipeline(source, pre, model, {&sink}, PipelineConfig{});
  ASSERT_TRUE(pipeline.start().ok);
  for (int i = 0; i < 2000 && sink.status_count() == 0; ++i)
    std::this_thread::sleep_for(1ms);
  pipeline.stop();
  EXPECT_EQ(log.count("stopping: "), 1) << "a stop is one line in the log, not a second at 0 fps";
  ASSERT_GT(sink.status_count(), 0u);
  EXPECT_EQ(sink.statuses.back().state, "stopping");
}

TEST(Pipeline, AFrameWhoseNetworkThrowsIsSkippedAndCountedAndServingGoesOn) {
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 6; ++i)
    items.push_back({capture::FrameStatus::kOk, 10 * i, 1 + i, {64, 64}});
  ScriptedSource source(items);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  ThrowingModel model([](int call) { return call == 1 || call == 2; });
  RecordingSink sink;
  Pipeline pipeline(source, pre, model, {&sink}, PipelineConfig{});
  using R = Pipeline::StepResult;
  std::vector<R> results;
  for (R r = R::kPose; r != R::kEndOfStream;)
    results.push_back(r = pipeline.step(10ms));
  EXPECT_EQ(results, (std::vector<R>{R::kPose, R::kRejected, R::kRejected, R::kPose, R::kPose,
                                     R::kPose, R::kEndOfStream}));
  EXPECT_EQ(sink.poses.size(), 4u);
  EXPECT_FALSE(pipeline.failed());
  EXPECT_EQ(pipeline.status().drops.at("errors"), 2u);
  EXPECT_EQ(pipeline.status().state, "finished");
}

TEST(Pipeline, AThrowingSinkCostsOneFrameNotTheProcess) {
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 3; ++i)
    items.push_back({capture::FrameStatus::kOk, 10, 1 + i, {64, 64}});
  ScriptedSource source(items);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  InputEchoModel model;
  ThrowingSink sink;
  Pipeline pipeline(source, pre, model, {&sink}, PipelineConfig{});
  while (pipeline.step(10ms) != Pipeline::StepResult::kEndOfStream) {
  }
  EXPECT_FALSE(pipeline.failed());
  EXPECT_EQ(sink.published, 2);
  EXPECT_EQ(pipeline.status().drops.at("errors"), 1u);
}

TEST(Pipeline, ANetworkThatKeepsThrowingFailsThePipelineWithTheReasonInsteadOfAborting) {
  EndlessSource source(EndlessSource::frame);
  ThrowingModel model([](int) { return true; });
  RecordingSink sink;
  PipelineConfig config;
  config.max_consecutive_errors = 5;
  const ThreadedRun run(source, model, sink, config);
  const Pipeline& pipeline = run.pipeline;
  EXPECT_TRUE(pipeline.failed());
  EXPECT_NE(pipeline.failure().find("5 frames in a row failed"), std::string::npos)
      << pipeline.failure();
  EXPECT_NE(pipeline.failure().find("simulated libtorch error"), std::string::npos);
  EXPECT_EQ(pipeline.status().state, "failed");
  EXPECT_TRUE(sink.poses.empty());
  ASSERT_FALSE(sink.statuses.empty());
  EXPECT_EQ(sink.statuses.back().state, "failed");  // clients are told too
  EXPECT_GE(sink.statuses.back().drops.at("errors"), 5u);
}

TEST(Pipeline, ASourceThatThrowsOrFailsEndsThePipelineAsFailedNamingTheSource) {
  for (const bool throws : {true, false}) {
    EndlessSource source([throws](uint64_t sequence) {
      if (sequence < 3) return EndlessSource::frame(sequence);
      if (throws) throw std::runtime_error("VIDIOC_DQBUF: No such device");
      capture::NextResult r;
      r.status = capture::FrameStatus::kError;
      r.message = "device gone";
      return r;
    });
    InputEchoModel model;
    RecordingSink sink;
    const ThreadedRun run(source, model, sink);
    const Pipeline& pipeline = run.pipeline;
    EXPECT_TRUE(pipeline.failed());
    EXPECT_NE(pipeline.failure().find("endless"), std::string::npos) << pipeline.failure();
    EXPECT_NE(pipeline.failure().find(throws ? "No such device" : "device gone"), std::string::npos)
        << pipeline.failure();
    EXPECT_EQ(pipeline.status().state, "failed");
  }
}

TEST(Pipeline, ABriefLossOfSignalIsReportedBeforeTheNextPeriodicStatus) {
  // The signal drops out for one read between frames, far shorter than the status period: the
  // sinks must still get a no_signal status, then running again (the soak test's unplug).
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 20; ++i) {
    if (i == 10) items.push_back({capture::FrameStatus::kNoSignal, 0, 0, {}});
    items.push_back({capture::FrameStatus::kOk, i, 1000 + i, {64, 64}});
  }
  ScriptedSource source(items);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  InputEchoModel model;
  RecordingSink sink;
  // The first (periodic) report has gone out before the signal drops: it cannot catch it.
  source.before_no_signal = [&sink] {
    for (int i = 0; i < 2000 && sink.status_count() == 0; ++i)
      std::this_thread::sleep_for(1ms);
  };
  PipelineConfig config;
  config.status_period_ms = 60000;  // no periodic report after the first during the test
  Pipeline pipeline(source, pre, model, {&sink}, config);
  ASSERT_TRUE(pipeline.start().ok);
  pipeline.wait_until_finished();
  pipeline.stop();
  std::vector<std::string> states;
  for (const PipelineStatus& s : sink.statuses)
    states.push_back(s.state);
  const auto no_signal = std::find(states.begin(), states.end(), "no_signal");
  ASSERT_NE(no_signal, states.end()) << "states: " << ::testing::PrintToString(states);
  EXPECT_EQ(states.front(), "running");
  EXPECT_EQ(states.back(), "finished");
  // Each state once: changes go out at once, nothing floods the clients.
  EXPECT_LE(states.size(), 4u) << ::testing::PrintToString(states);
}

TEST(Pipeline, ThreadedModeDeliversTheNewestFramesAndEndsWithTheStream) {
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 200; ++i)
    items.push_back({capture::FrameStatus::kOk, i % 256, 1000 + i, {64, 64}});
  ScriptedSource source(items);
  InputEchoModel model;
  RecordingSink sink;
  const ThreadedRun run(source, model, sink);
  ASSERT_FALSE(sink.poses.empty());
  // Newest wins: whatever was dropped, poses never go back in time and the last frame arrives.
  for (size_t i = 1; i < sink.poses.size(); ++i) {
    EXPECT_GT(sink.poses[i].sequence, sink.poses[i - 1].sequence);
  }
  EXPECT_EQ(sink.poses.back().sequence, 199u);
  const auto status = run.pipeline.status();
  EXPECT_EQ(status.drops.at("stale") + sink.poses.size(), 200u);
}

}  // namespace
}  // namespace ego3dpose::pipeline

namespace ego3dpose::pipeline {
namespace {

TEST(Pipeline, PreviewsShowWhatTheNetworkSawOnlyForFramesASinkAsksFor) {
  std::vector<ScriptedSource::Item> items;
  for (int i = 0; i < 4; ++i)
    items.push_back({capture::FrameStatus::kOk, 60, 5000 + i * 33, {64, 64}});
  ScriptedSource source(items);
  const StereoRig rig = small_rig();
  preproc::StereoPreprocessor pre(rig, small_preproc());
  TwoDJointModel model;
  RecordingSink poses;  // wants no previews: the default
  PreviewSink viewer;
  Pipeline pipeline(source, pre, model, {&poses, &viewer}, PipelineConfig{});
  while (pipeline.step(10ms) == Pipeline::StepResult::kPose) {
  }
  ASSERT_EQ(viewer.asked.size(), 4u);
  ASSERT_EQ(viewer.previews.size(), 2u) << "frames 0 and 2 were asked for";
  const PreviewFrame& first = *viewer.previews[0];
  EXPECT_EQ(first.sequence, 0u);
  EXPECT_EQ(first.capture_ns, 5000);
  EXPECT_EQ(viewer.previews[1]->sequence, 2u);
  EXPECT_EQ(first.width, 16);
  EXPECT_EQ(first.height, 16);
  EXPECT_EQ(first.joints_2d_px[2], 3.5f);
  EXPECT_TRUE(std::isnan(first.joints_2d_px[0]));
  // The JPEGs decode to the preprocessed images: grey 60 on the left, 195 on the right.
  for (const auto& [jpeg, grey] :
       {std::pair{&first.left_jpeg, 60}, std::pair{&first.right_jpeg, 195}}) {
    // libjpeg-turbo, as the encoder (cv::imdecode's codec lookup locks GDAL's mutexes in an
    // order ThreadSanitizer reports).
    capture::MjpegDecoder decoder;
    cv::Mat image(16, 16, CV_8UC3);
    ASSERT_EQ(decoder.decode(reinterpret_cast<const uint8_t*>(jpeg->data()), jpeg->size(), image),
              capture::MjpegStatus::kOk);
    const cv::Scalar mean = cv::mean(image);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(mean[c], grey, 3.0) << "channel " << c;
  }
}

}  // namespace
}  // namespace ego3dpose::pipeline
