#pragma once
// The adapters that connect the pipeline to the network and to the pose server; shared by the
// daemon and `ego3dpose bench pipeline`.

#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/publish/pose_server.hpp>

namespace ego3dpose::app {

// The network behind the pipeline's interface.
class EstimatorModel final : public pipeline::PoseModel {
 public:
  explicit EstimatorModel(model::PoseEstimator& estimator) : estimator_(estimator) {}
  void estimate(const float* input, PoseFrame& out) override;

 private:
  model::PoseEstimator& estimator_;
};

class ServerSink final : public pipeline::PoseSink {
 public:
  explicit ServerSink(publish::PoseServer& server) : server_(server) {}
  void publish(const std::shared_ptr<const PoseFrame>& pose) override { server_.publish(pose); }
  void publish_status(const PipelineStatus& status) override { server_.publish_status(status); }

 private:
  publish::PoseServer& server_;
};

}  // namespace ego3dpose::app
