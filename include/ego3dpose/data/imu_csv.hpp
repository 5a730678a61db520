#pragma once
// IMU samples as EuRoC stores them (<root>/mav0/imu0/data.csv, issue 35):
//
//   #timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],
//       a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]
//
// one row per sample, in time order: the gyroscope's rates and the accelerometer's specific force
// in the IMU's frame (ours: the rig's device frame, core/imu.hpp).
//
// Thread contract: pure functions.

#include <string>
#include <string_view>
#include <vector>

#include <ego3dpose/core/imu.hpp>

namespace ego3dpose::data {

// Parses data.csv text; `source` names it in errors. Throws DatasetError naming the source, the
// line and the problem: a row without 7 numbers, a value that is not finite, a timestamp that is
// not after the previous row's.
std::vector<ImuSample> parse_imu_csv(std::string_view text, const std::string& source);
std::vector<ImuSample> read_imu_csv(const std::string& path);

// The header and one row per sample (timestamps must increase; throws std::invalid_argument
// otherwise). Values are printed so that they read back to the same doubles.
std::string format_imu_csv(const std::vector<ImuSample>& samples);
// Written atomically (core/atomic_file.hpp).
void write_imu_csv(const std::string& path, const std::vector<ImuSample>& samples);

}  // namespace ego3dpose::data
