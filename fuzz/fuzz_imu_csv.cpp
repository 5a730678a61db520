// Fuzz target: an IMU recording, EuRoC's imu0/data.csv (data::parse_imu_csv, issue 35).
//
// Input: the file's text. Expected outcome for bad input: DatasetError. Samples that parse have
// finite values and increasing timestamps, and survive format_imu_csv unchanged.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ego3dpose;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<ImuSample> samples;
  try {
    samples = data::parse_imu_csv(text, "fuzz/imu0/data.csv");
  } catch (const data::DatasetError&) {
    return 0;
  }
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!samples[i].gyro_rad_s.allFinite() || !samples[i].accel_m_s2.allFinite()) std::abort();
    if (i > 0 && samples[i].t_ns <= samples[i - 1].t_ns) std::abort();
  }
  const std::vector<ImuSample> again =
      data::parse_imu_csv(data::format_imu_csv(samples), "fuzz/formatted.csv");
  if (again.size() != samples.size()) std::abort();
  for (size_t i = 0; i < samples.size(); ++i) {
    if (again[i].t_ns != samples[i].t_ns || again[i].gyro_rad_s != samples[i].gyro_rad_s ||
        again[i].accel_m_s2 != samples[i].accel_m_s2) {
      std::abort();
    }
  }
  return 0;
}
