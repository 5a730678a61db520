// Fuzz target: BVH motion files (sim::parse_bvh) and the clip operations synthesis applies to
// what it reads (global transforms, joint selection, slicing, resampling).
//
// Input: the BVH text. Expected outcome for bad input: MotionError.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include <ego3dpose/sim/motion.hpp>

#include "fuzz_support.hpp"
#include "motion_checks.hpp"

namespace {

// Resampling allocates frames for the clip's whole duration; bound it so the fuzzer explores
// parsing rather than the size of legitimate long clips (30 fps, < 10 minutes).
constexpr double kMaxResampledFrames = 18000;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ego3dpose::sim;
  const std::string text(reinterpret_cast<const char*>(data), size);
  SourceMotion motion;
  try {
    motion = parse_bvh(text, "fuzz.bvh");
  } catch (const MotionError&) {
    return 0;
  }
  ego3dpose::fuzz::check_motion_shape(motion);
  for (size_t j = 0; j < motion.joints.size(); ++j) {
    const int parent = motion.joints[j].parent;
    if (parent >= static_cast<int>(j) || (parent < 0 && j != 0)) std::abort();  // parents first
  }
  const size_t frames = std::min<size_t>(motion.num_frames(), 3);
  for (size_t f = 0; f < frames; ++f)
    (void)motion.global_transforms(f);
  if (!motion.joints.empty()) {
    const SourceMotion kept = keep_joints(motion, {motion.joints.back().name});
    if (kept.num_frames() > 0) (void)kept.global_transforms(0);
  }
  (void)slice(motion, 0, frames);
  const double duration_s = static_cast<double>(motion.num_frames()) * motion.frame_time_s;
  if (duration_s * 30.0 < kMaxResampledFrames) {
    const SourceMotion resampled = resample(motion, 30.0, 1.25);
    if (resampled.num_frames() > 0) (void)resampled.global_transforms(0);
  }
  return 0;
}
