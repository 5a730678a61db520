#pragma once
// A procedural stereo dataset for smoke tests of training and inference: a randomly perturbed
// body in front of a downward-looking equidistant-fisheye stereo pair, each joint drawn as a
// coloured Gaussian blob at its projection, with the full targets (joint and PE heatmaps, pixel
// lengths, limb directions) from core's targets module. No files, no OpenCV; deterministic per
// (seed, index). It is a toy: it checks that the network can learn, not how well it generalises.
//
// Thread contract: immutable after construction; load() is safe from several threads.

#include <cstdint>

#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/core/targets.hpp>

namespace ego3dpose::model {

struct BlobSamplesConfig {
  size_t count = 64;
  int image_size = 256;
  uint64_t seed = 1;
  double joint_jitter_m = 0.08;  // per-joint uniform perturbation of the base pose
  double baseline_m = 0.12;      // right camera = left camera moved +x by this
  double blob_sigma_px = 0.0;    // 0: image_size / 64
  targets::PeRepresentation pe_representation = targets::PeRepresentation::kTrig;
  bool subpixel_joint_targets = false;
};

class BlobSampleSource : public SampleSource {
 public:
  explicit BlobSampleSource(const BlobSamplesConfig& config);
  size_t size() const override { return config_.count; }
  StereoSample load(size_t index) const override;

 private:
  BlobSamplesConfig config_;
};

}  // namespace ego3dpose::model
