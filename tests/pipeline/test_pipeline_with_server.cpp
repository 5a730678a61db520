// The daemon's own threads together: the pipeline's capture and inference threads filling pose
// frames while the pose server's io thread encodes them for clients, as in ego3dposed. Under
// ThreadSanitizer (CI) this checks that a frame is reused only after every publisher is done
// with it (the pool's hand-back), which the modules' own tests cannot see.
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/pose_server.hpp>
#include <ego3dpose/publish/wire.hpp>

#include "support/frame_sources.hpp"

namespace ego3dpose::pipeline {
namespace {

using namespace std::chrono_literals;

// Writes every joint from the input, so a frame reused too early shows torn values.
class FillingModel final : public PoseModel {
 public:
  void estimate(const float* input, PoseFrame& out) override {
    out.joints_m.fill(input[0]);
    out.limb_directions.fill(input[0]);
    out.valid = true;
    out.confidence = 1.0f;
  }
};

class ServerSink final : public PoseSink {
 public:
  explicit ServerSink(publish::PoseServer& server) : server_(server) {}
  void publish(const std::shared_ptr<const PoseFrame>& pose) override { server_.publish(pose); }
  void publish_status(const PipelineStatus& status) override { server_.publish_status(status); }

 private:
  publish::PoseServer& server_;
};

TEST(PipelineWithServer, ClientsGetWholePosesWhileThePipelineReusesFrames) {
  publish::PublishConfig config;
  config.tcp_port = config.json_port = config.websocket_port = 0;
  publish::PoseServer server(config, publish::make_hello(unrealego_skeleton(), "test"));
  server.start();
  auto binary = publish::PoseClient::connect("127.0.0.1", server.tcp_port(), 5s);
  auto json = publish::PoseClient::connect("127.0.0.1", server.json_port(), 5s);

  test::PooledSource source(32);  // endless: stopped once both clients have read enough
  const StereoRig rig = test::square_rig(32);
  preproc::PreprocConfig pc;
  pc.output_size = 16;
  preproc::StereoPreprocessor pre(rig, pc);
  FillingModel model;
  ServerSink sink(server);
  PipelineConfig pipeline_config;
  pipeline_config.pose_pool = 2;  // few frames: each is reused while clients may still hold it
  Pipeline pipeline(source, pre, model, {&sink}, pipeline_config);
  ASSERT_TRUE(pipeline.start().ok);
  std::atomic<int> poses{0};
  auto read_whole_poses = [&poses](publish::PoseClient& client) {
    for (int i = 0; i < 50; ++i) {
      const auto pose = client.read_pose(10s);
      ASSERT_TRUE(pose.ok()) << pose.error();
      for (float v : pose.value().joints_m) {
        ASSERT_EQ(v, pose.value().joints_m[0]) << "a pose mixes two frames";
      }
      ++poses;
    }
  };
  std::thread binary_reader(read_whole_poses, std::ref(*binary));
  std::thread json_reader(read_whole_poses, std::ref(*json));
  binary_reader.join();
  json_reader.join();
  pipeline.stop();
  server.stop();
  EXPECT_EQ(poses.load(), 100);
}

}  // namespace
}  // namespace ego3dpose::pipeline
