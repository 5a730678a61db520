#pragma once
// The adapters that connect the pipeline to the network and to the pose server; shared by the
// daemon and `ego3dpose bench pipeline`.

#include <optional>
#include <string>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/one_euro.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/publish/pose_server.hpp>
#include <ego3dpose/publish/vmc.hpp>

namespace ego3dpose::app {

// How far the rays of the cameras a model's lifter was trained for are from those of the cameras
// it is given (both ray tables of the network inputs): a warning naming both when they differ by
// more than half a degree or 5 mm of camera position, nullopt when the model fits the cameras.
std::optional<std::string> lifter_rig_mismatch(const model::LifterGeometry& trained,
                                               const model::LifterGeometry& given,
                                               const std::string& model_name,
                                               const std::string& rig_name);

// Why a network output cannot be a body (a non-finite value, a joint further from the pelvis
// than any body reaches), or nullopt when it can. Such a pose goes out with valid = false.
std::optional<std::string> implausible_pose(const PoseFrame& pose);

// The network behind the pipeline's interface, with the temporal smoothing when enabled (every
// publisher then sends smoothed joints). An implausible output is marked invalid (clients see
// valid: false, VMC holds the last good pose, the smoother restarts) and logged, rate-limited.
class EstimatorModel final : public pipeline::PoseModel {
 public:
  explicit EstimatorModel(model::PoseEstimator& estimator, const SmoothingConfig& smoothing = {})
      : estimator_(estimator) {
    if (smoothing.enabled) smoother_.emplace(smoothing);
  }
  void estimate(const float* input, PoseFrame& out) override;
  // What a model with gravity or height inputs is told: down from each pose's down_device,
  // turned into the left camera's frame by the rig's mounting, and the wearer's height (0: not
  // given). Without this the lifter is told nothing.
  void set_wearer(const StereoRig& rig, double height_m);

 private:
  model::PoseEstimator& estimator_;
  std::optional<Eigen::Matrix3d> left_from_device_;
  std::optional<float> height_m_;
  std::optional<PoseSmoother> smoother_;
  log::Limiter invalid_log_;
};

class ServerSink final : public pipeline::PoseSink {
 public:
  explicit ServerSink(publish::PoseServer& server) : server_(server) {}
  void publish(const std::shared_ptr<const PoseFrame>& pose) override { server_.publish(pose); }
  void publish_status(const PipelineStatus& status) override { server_.publish_status(status); }
  bool wants_preview(int64_t capture_ns) override { return server_.wants_preview(capture_ns); }
  void publish_preview(const std::shared_ptr<const PreviewFrame>& preview) override {
    server_.publish_preview(preview);
  }

 private:
  publish::PoseServer& server_;
};

// VMC (OSC over UDP) to avatar software.
class VmcSink final : public pipeline::PoseSink {
 public:
  // Without an IMU the avatar's axes come from the left camera's mounting in `rig` (the head
  // upright).
  // With down (PoseFrame::down_device) the avatar stands upright and its head turns as the
  // headset does.
  VmcSink(const publish::VmcConfig& config, const StereoRig& rig)
      : sender_(config, publish::avatar_from_camera(rig.T_device_from_left.rotation()),
                rig.T_device_from_left.rotation()) {}
  void publish(const std::shared_ptr<const PoseFrame>& pose) override { sender_.send(*pose); }
  void publish_status(const PipelineStatus&) override {}

 private:
  publish::VmcSender sender_;
};

}  // namespace ego3dpose::app
