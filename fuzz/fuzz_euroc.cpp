// Fuzz target: a recorded EuRoC / TUM-VI sequence (data::read_euroc): data.csv and sensor.yaml
// of both cameras.
//
// Input: up to four files joined by kPartSeparator: cam0/data.csv, cam0/sensor.yaml,
// cam1/data.csv, cam1/sensor.yaml; when only the first two are given, cam1 gets the same.
// Expected outcome for bad input: DatasetError. A sequence that loads must have usable cameras
// and consistent lists.

#include <cstdint>
#include <cstdlib>
#include <string>

#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fz = ego3dpose::fuzz;
  auto parts = fz::split_parts(data, size, 4);
  if (parts[2].empty() && parts[3].empty()) {
    parts[2] = parts[0];
    parts[3] = parts[1];
  }
  fz::write_scratch("euroc/mav0/cam0/data.csv", parts[0]);
  fz::write_scratch("euroc/mav0/cam0/sensor.yaml", parts[1]);
  fz::write_scratch("euroc/mav0/cam1/data.csv", parts[2]);
  fz::write_scratch("euroc/mav0/cam1/sensor.yaml", parts[3]);
  try {
    const ego3dpose::data::EurocSequence seq =
        ego3dpose::data::read_euroc(fz::scratch_dir() + "/euroc");
    fz::exercise_camera(*seq.rig.left);
    fz::exercise_camera(*seq.rig.right);
    const size_t n = seq.timestamps_ns.size();
    if (seq.image_paths[0].size() != n || seq.image_paths[1].size() != n ||
        seq.ground_truth_paths.size() != n) {
      std::abort();
    }
    for (size_t i = 1; i < n; ++i) {
      if (seq.timestamps_ns[i] <= seq.timestamps_ns[i - 1]) std::abort();  // "in time order"
    }
  } catch (const ego3dpose::data::DatasetError&) {
  }
  return 0;
}
