// EuRoC's imu0/data.csv: what we write reads back exactly, what EuRoC writes reads, and every
// kind of bad row is refused naming the file and line.
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "support/temp_dir.hpp"

namespace ego3dpose::data {
namespace {

std::string error_of(const std::string& text) {
  try {
    parse_imu_csv(text, "imu0/data.csv");
  } catch (const DatasetError& e) {
    return e.what();
  }
  return "";
}

TEST(ImuCsv, WhatWeWriteReadsBackToTheSameSamples) {
  std::vector<ImuSample> samples;
  for (int i = 0; i < 50; ++i) {
    ImuSample s;
    s.t_ns = 1'403'636'579'758'555'392 + i * 5'000'000LL;
    s.gyro_rad_s = {0.1 * i + 1e-17, -2.0 / 3.0, 1e-300};
    s.accel_m_s2 = {9.80665, -0.1 * i, 1.0 / 7.0};
    samples.push_back(s);
  }
  test::TempDir dir;
  const std::string path = dir.file("data.csv");
  write_imu_csv(path, samples);
  const std::vector<ImuSample> back = read_imu_csv(path);
  ASSERT_EQ(back.size(), samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    EXPECT_EQ(back[i].t_ns, samples[i].t_ns);
    EXPECT_EQ(back[i].gyro_rad_s, samples[i].gyro_rad_s);
    EXPECT_EQ(back[i].accel_m_s2, samples[i].accel_m_s2);
  }
}

TEST(ImuCsv, ReadsEurocsOwnRows) {
  // The first rows of EuRoC MH_01's imu0/data.csv, as it writes them (CRLF, no spaces).
  const std::string euroc =
      "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m "
      "s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\r\n"
      "1403636579758555392,-0.099134701513277898,0.14730578886832138,0.02722713633111154,"
      "8.1476917083333333,-0.37592158333333331,-2.4026292499999999\r\n"
      "1403636579763555584,-0.099134701513277898,0.14032447186034408,0.029321531433504733,"
      "8.033280791666666,-0.40861041666666664,-2.4026292499999999\r\n";
  const std::vector<ImuSample> s = parse_imu_csv(euroc, "MH_01/imu0/data.csv");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[1].t_ns, 1403636579763555584LL);
  EXPECT_DOUBLE_EQ(s[0].accel_m_s2.x(), 8.1476917083333333);
  EXPECT_DOUBLE_EQ(s[1].gyro_rad_s.z(), 0.029321531433504733);
}

TEST(ImuCsv, BadRowsNameTheFileTheLineAndTheProblem) {
  EXPECT_EQ(error_of("#h\n1,2,3,4,5,6\n"),
            "imu0/data.csv:2: expected 7 columns (timestamp [ns], 3 gyroscope rad/s, 3 "
            "accelerometer m/s^2), found 6");
  EXPECT_EQ(error_of("1,2,3,4,5,6,7,8\n").find("found 8") != std::string::npos, true);
  EXPECT_EQ(error_of("x1,0,0,0,0,0,9.8\n"), "imu0/data.csv:1: bad timestamp 'x1'");
  EXPECT_EQ(error_of("99999999999999999999,0,0,0,0,0,9.8\n"),
            "imu0/data.csv:1: bad timestamp '99999999999999999999'");
  EXPECT_EQ(error_of("1,0,0,abc,0,0,9.8\n"), "imu0/data.csv:1: bad number 'abc'");
  EXPECT_EQ(error_of("1,0,0,nan,0,0,9.8\n"), "imu0/data.csv:1: value 'nan' is not finite");
  EXPECT_EQ(error_of("1,0,0,0,0,0,1e999\n"), "imu0/data.csv:1: value '1e999' is not finite");
  EXPECT_EQ(error_of("5,0,0,0,0,0,9.8\n5,0,0,0,0,0,9.8\n"),
            "imu0/data.csv:2: timestamp 5 is not after the previous row's 5");
  EXPECT_EQ(error_of("5,0,0,0,0,0,9.8\n4,0,0,0,0,0,9.8\n"),
            "imu0/data.csv:2: timestamp 4 is not after the previous row's 5");
  EXPECT_EQ(error_of(""), "") << "an empty file is no samples";
  EXPECT_THROW(read_imu_csv("/nonexistent/imu0/data.csv"), DatasetError);
}

}  // namespace
}  // namespace ego3dpose::data
