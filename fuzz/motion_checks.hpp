#pragma once
// Invariants every parsed SourceMotion must hold, whichever reader made it (fuzz_bvh,
// fuzz_deepmimic): one rotation and one translation per joint in every frame. Aborts otherwise,
// which libFuzzer reports as a crash.

#include <cstdlib>

#include <ego3dpose/sim/motion.hpp>

namespace ego3dpose::fuzz {

inline void check_motion_shape(const sim::SourceMotion& motion) {
  if (motion.rotations.size() != motion.translations.size()) std::abort();
  for (size_t f = 0; f < motion.num_frames(); ++f) {
    if (motion.rotations[f].size() != motion.joints.size() ||
        motion.translations[f].size() != motion.joints.size()) {
      std::abort();
    }
  }
}

}  // namespace ego3dpose::fuzz
