#pragma once
// One preprocessed stereo training/evaluation example, as the data loader hands it to the
// trainer and evaluator. Plain buffers, so src/data need not link libtorch.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <ego3dpose/core/targets.hpp>

namespace ego3dpose {

struct StereoSample {
  // Per view (0 = left, 1 = right): 3×S×S float, RGB, ImageNet-normalised (preproc's output).
  std::array<std::vector<float>, 2> images;
  int image_size = 256;
  std::array<targets::ViewTargets, 2> targets;
  // J×3 joints in the left camera's orientation, metres: UnrealEgo's 16, pelvis-relative, in
  // reference §1.1 order; or EgoCap's 18 in its §1.3 order, in camera 0's frame (EgoCap has no
  // pelvis; data::EgoCapSource).
  std::vector<float> pose_local_m;
  // L×3 unit limb directions (targets::limb_orientations of the same pose; 14 or EgoCap's 16).
  std::vector<float> limb_directions;
  // Per view, the ground-truth 2D joints (J×2, pixels of the S×S input, may lie outside it) and
  // per joint 0 = out of view, 1 = occluded, 2 = visible (JointViewState in keypoints.hpp); a
  // dataset without visibility flags marks joints inside the image visible. Empty when the
  // source has no 2D labels.
  std::array<std::vector<float>, 2> joints_2d_px;
  std::array<std::vector<uint8_t>, 2> joint_states;
  // Unit "down" in the left camera's frame (3 floats) where the dataset records the cameras' world
  // poses (ours; core/gravity.hpp); empty where it does not (real UnrealEgo, EgoCap).
  std::vector<float> down_left;
  std::string category;  // motion category id ("001".."030") or our own name
  std::string id;        // sequence/frame, for reports
};

// A random-access collection of samples.
// Thread contract: `load` is safe to call from several threads at once (loaders prefetch).
class SampleSource {
 public:
  virtual ~SampleSource() = default;
  virtual size_t size() const = 0;
  virtual StereoSample load(size_t index) const = 0;
  // Samples in one training epoch. A source that makes a new sample for every index (frames
  // rendered as training goes) has far more indices than an epoch takes; the trainer then gives
  // epoch e the indices [(e − 1)·epoch_size, e·epoch_size), so no sample is seen twice.
  virtual size_t epoch_size() const { return size(); }
  // Only the sample's pose_local_m, for statistics over many samples (the trainer's stage-2
  // target standardisation). The default loads the whole sample; a source whose poses are
  // cheaper to read than its images overrides it.
  virtual std::vector<float> pose_local_m(size_t index) const { return load(index).pose_local_m; }
};

}  // namespace ego3dpose
