#pragma once
// Frame sources and rigs for pipeline tests and benchmarks.

#include <algorithm>
#include <cstdint>
#include <memory>

#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>

namespace ego3dpose::test {

// Two ideal equidistant size×size cameras.
inline StereoRig square_rig(int size) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = size;
  p.fx = p.fy = size * 0.3;
  p.cx = p.cy = size / 2.0 - 0.5;
  StereoRig rig;
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  return rig;
}

// A live-like source: hands out pool buffers, filled in place (as the V4L2 source decodes into
// them) with a level that changes per frame, stamped with CLOCK_MONOTONIC. Allocates nothing
// per frame. `frames` pairs, then end of stream.
class PooledSource final : public capture::FrameSource {
 public:
  explicit PooledSource(int size, uint64_t frames = UINT64_MAX) : pool_(8, size, size, CV_8UC3), frames_(frames) {}
  capture::StartResult start() override { return {}; }
  capture::NextResult next(std::chrono::nanoseconds) override {
    capture::NextResult r;
    if (sequence_ >= frames_) {
      r.status = capture::FrameStatus::kEndOfStream;
      return r;
    }
    capture::PoolLease left = pool_.acquire(), right = pool_.acquire();
    if (!left || !right) {
      r.status = capture::FrameStatus::kTimeout;  // the consumer holds them all
      return r;
    }
    // By hand: cv::Mat::setTo allocates a scratch buffer per call.
    fill(left.image(), static_cast<uint8_t>(sequence_ % 200));
    fill(right.image(), 50);
    r.status = capture::FrameStatus::kOk;
    r.frame.left = left.image();
    r.frame.right = right.image();
    r.frame.timestamp_ns = pipeline::monotonic_now_ns();
    r.frame.sequence = sequence_++;
    r.frame.leases[0] = std::move(left);
    r.frame.leases[1] = std::move(right);
    return r;
  }
  void stop() override {}
  capture::DropCounters counters() const override { return {}; }
  std::string describe() const override { return "pooled"; }

 private:
  static void fill(cv::Mat& image, uint8_t value) {
    std::fill(image.data, image.data + image.total() * image.elemSize(), value);
  }
  capture::FramePool pool_;
  uint64_t frames_;
  uint64_t sequence_ = 0;
};

}  // namespace ego3dpose::test
