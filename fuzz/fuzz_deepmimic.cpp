// Fuzz target: DeepMimic motion files with their humanoid character file (sim::read_deepmimic).
//
// Input: the motion JSON, kPartSeparator, then the character JSON. Expected outcome for bad
// input: MotionError.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>

#include <ego3dpose/sim/motion.hpp>

#include "fuzz_support.hpp"
#include "motion_checks.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fz = ego3dpose::fuzz;
  using namespace ego3dpose::sim;
  const auto parts = fz::split_parts(data, size, 2);
  const std::string motion_path = fz::write_scratch("deepmimic/clip.txt", parts[0]);
  const std::string character_path = fz::write_scratch("deepmimic/character.txt", parts[1]);
  SourceMotion motion;
  try {
    motion = read_deepmimic(motion_path, character_path);
  } catch (const MotionError&) {
    return 0;
  }
  fz::check_motion_shape(motion);
  const size_t frames = std::min<size_t>(motion.num_frames(), 3);
  for (size_t f = 0; f < frames; ++f)
    (void)motion.global_transforms(f);
  return 0;
}
