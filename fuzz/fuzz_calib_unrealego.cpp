// Fuzz target: UnrealEgo's fisheye calibration JSON, read by load_unrealego_calibration.
//
// Input: the file's contents. Expected outcome for bad input: CalibrationError (or ConfigError).
// A camera that loads must be usable: it projects and unprojects without UB.

#include <cstdint>
#include <string>
#include <string_view>

#include <ego3dpose/core/calibration_io.hpp>
#include <ego3dpose/core/config_reader.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ego3dpose::fuzz::fuzz_camera_file(data, size, "calibration.json", [](const std::string& path) {
    return ego3dpose::load_unrealego_calibration(path);
  });
  return 0;
}
