// Fuzz target: rig files (config/rigs/*.yaml) read by load_rig.
//
// Input: the rig YAML, optionally followed by kPartSeparator and the contents of a calibration
// file the rig may name as `file: calib.dat` (beside the rig file).
// Expected outcome for bad input: ConfigError (load_rig's contract). A rig that loads must be
// usable (its cameras project and unproject) and must load again after save_rig.

#include <cstdint>
#include <string>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fz = ego3dpose::fuzz;
  const auto parts = fz::split_parts(data, size, 2);
  fz::write_scratch("rig/calib.dat", parts[1]);
  const std::string path = fz::write_scratch("rig/rig.yaml", parts[0]);
  ego3dpose::StereoRig rig;
  try {
    rig = ego3dpose::load_rig(path);
  } catch (const ego3dpose::ConfigError&) {
    return 0;
  }
  fz::exercise_camera(*rig.left);
  fz::exercise_camera(*rig.right);
  (void)rig.baseline_m();
  // save_rig writes both cameras inline; what it writes must load (no ConfigError escapes).
  const std::string saved = fz::scratch_dir() + "/rig/saved.yaml";
  ego3dpose::save_rig(rig, saved);
  const ego3dpose::StereoRig again = ego3dpose::load_rig(saved);
  fz::exercise_camera(*again.left);
  return 0;
}
