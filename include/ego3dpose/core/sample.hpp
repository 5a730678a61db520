#pragma once
// One preprocessed stereo training/evaluation example, as the data loader hands it to the
// trainer and evaluator. Plain buffers, so src/data need not link libtorch.

#include <array>
#include <cstddef>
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
};

}  // namespace ego3dpose
