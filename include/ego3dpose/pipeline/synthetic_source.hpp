#pragma once
// A FrameSource that renders the synthetic generator's scenes live: a demo and test source that
// needs no camera and no recording. Frames are rendered at the network's input size through the
// preprocessed camera models (the generator's direct 256×256 path), so the daemon runs this
// source with the preprocessed rig (`rig()`) and the crop is the identity.
//
// Thread contract: see capture::FrameSource (one consumer thread).

#include <array>
#include <atomic>
#include <memory>
#include <string>

#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/capture/replay.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::pipeline {

class SyntheticSource final : public capture::FrameSource {
 public:
  struct Options {
    double rate_hz = 30.0;  // 0: as fast as the renderer goes
    uint64_t seed = 1;
    int image_size = 256;
    int frames_in_flight = 2;
  };
  // `rig` is the native rig the scenes are filmed with.
  SyntheticSource(const sim::SynthConfig& config, const StereoRig& rig, const Options& options,
                  capture::Clock& clock);
  ~SyntheticSource() override;

  capture::StartResult start() override;
  capture::NextResult next(std::chrono::nanoseconds timeout) override;
  void stop() override;
  capture::DropCounters counters() const override;
  std::string describe() const override;

  // The rig of the rendered images (input-size cameras, same poses).
  const StereoRig& rig() const { return render_rig_; }
  // Ground truth of the last delivered frame, for tests and overlays.
  const sim::RenderedFrame& last_frame() const { return last_; }

 private:
  Options options_;
  StereoRig render_rig_;
  std::unique_ptr<sim::SynthGenerator> generator_;
  capture::Pacer pacer_;
  std::unique_ptr<capture::FramePool> pool_;
  sim::Sequence sequence_;
  int sequence_index_ = 0;
  size_t frame_ = 0;
  bool scheduled_ = false;
  int64_t due_ns_ = 0;
  uint64_t delivered_ = 0;
  std::atomic<uint64_t> delivered_count_{0};
  std::atomic<uint64_t> pool_exhausted_{0};
  sim::RenderedFrame last_;
};

}  // namespace ego3dpose::pipeline
