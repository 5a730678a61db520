// The IIO IMU reader: the scan format the kernel documents, and the reader against the emulated
// kernel (sysfs + character device) of mpu6050/bmi160-style and icm42600-style drivers,
// including unplug, stalls, garbage and bad attributes.
#include <cmath>

#include <gtest/gtest.h>

#include <ego3dpose/capture/iio.hpp>
#include <ego3dpose/capture/iio_emulator.hpp>

using namespace ego3dpose;
using namespace ego3dpose::capture;

namespace {

IioScanType type_of(const std::string& text) {
  std::string error;
  auto type = parse_iio_scan_type(text, &error);
  EXPECT_TRUE(type.has_value()) << error;
  return type.value_or(IioScanType{});
}

IioImuOptions options_for(const std::string& device, double rate_hz) {
  IioImuOptions options;
  options.device = device;
  options.rate_hz = rate_hz;
  return options;
}

// Reads for `ms` of virtual time.
std::vector<ImuSample> read_for(IioImu& imu, IioEmulator& emu, int ms) {
  std::vector<ImuSample> out;
  const int64_t end = emu.now_ns() + int64_t{ms} * 1'000'000;
  while (emu.now_ns() < end) {
    const IoStatus status = imu.read(10, out);
    EXPECT_TRUE(status.ok()) << status.message;
    if (!status.ok()) break;
  }
  return out;
}

// A head turning about the IMU's z at 1 rad/s while tilted 30° about x.
ImuSample turning(int64_t t_ns) {
  ImuSample s;
  s.t_ns = t_ns;
  const double tilt = 30.0 * M_PI / 180.0;
  s.accel_m_s2 = Eigen::Vector3d(0, kGravity * std::sin(tilt), kGravity * std::cos(tilt));
  s.gyro_rad_s = Eigen::Vector3d(0.2, -0.1, 1.0);
  return s;
}

}  // namespace

TEST(IioScanType, ParsesTheKernelsFormat) {
  IioScanType t = type_of("le:s16/16>>0\n");
  EXPECT_FALSE(t.big_endian);
  EXPECT_TRUE(t.is_signed);
  EXPECT_EQ(t.bits, 16);
  EXPECT_EQ(t.storage_bits, 16);
  EXPECT_EQ(t.shift, 0);
  t = type_of("be:u12/16>>4");
  EXPECT_TRUE(t.big_endian);
  EXPECT_FALSE(t.is_signed);
  EXPECT_EQ(t.bits, 12);
  EXPECT_EQ(t.shift, 4);
  t = type_of("le:s16/16X3>>0");
  EXPECT_EQ(t.repeat, 3);
  EXPECT_EQ(t.storage_bytes(), 6);
  EXPECT_EQ(type_of("le:s64/64>>0").storage_bytes(), 8);
}

TEST(IioScanType, RejectsWhatTheKernelNeverWrites) {
  for (const char* bad :
       {"", "xx:s16/16>>0", "le:q16/16>>0", "le:s17/16>>0", "le:s16/24>>0", "le:s16/16>>",
        "le:s16/16>>1 junk", "le:s16", "le:s12/16>>8", "le:s16/16X0>>0"}) {
    std::string error;
    EXPECT_FALSE(parse_iio_scan_type(bad, &error).has_value()) << bad;
    EXPECT_NE(error.find("scan type"), std::string::npos) << bad << ": " << error;
  }
}

TEST(IioScanType, DecodesEndiannessShiftAndSign) {
  const uint8_t le_min[2] = {0x00, 0x80};
  EXPECT_EQ(decode_iio_element(type_of("le:s16/16>>0"), le_min), -32768);
  const uint8_t be_12[2] = {0xFF, 0xF0};  // 0xFFF << 4: -1 in 12 bits
  EXPECT_EQ(decode_iio_element(type_of("be:s12/16>>4"), be_12), -1);
  EXPECT_EQ(decode_iio_element(type_of("be:u12/16>>4"), be_12), 4095);
  const uint8_t le_u[2] = {0xFF, 0xFF};
  EXPECT_EQ(decode_iio_element(type_of("le:u12/16>>0"), le_u), 4095);
  const uint8_t le_ts[8] = {0x01, 0x02, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(decode_iio_element(type_of("le:s64/64>>0"), le_ts), 0x0201);
}

TEST(IioScanLayout, AlignsEachElementToItsSizeAndPadsTheScanToTheLargest) {
  auto element = [](const char* name, int index, const char* type) {
    IioScanElement e;
    e.name = name;
    e.index = index;
    e.type = type_of(type);
    return e;
  };
  std::string error;
  // Three s16 axes and a timestamp (index order, not listing order): 6 bytes, then the s64 at 8.
  auto layout = make_iio_scan_layout(
      {element("timestamp", 7, "le:s64/64>>0"), element("accel_y", 1, "le:s16/16>>0"),
       element("accel_x", 0, "le:s16/16>>0"), element("accel_z", 2, "le:s16/16>>0")},
      &error);
  ASSERT_TRUE(layout) << error;
  EXPECT_EQ(layout->find("accel_x")->offset, 0u);
  EXPECT_EQ(layout->find("accel_y")->offset, 2u);
  EXPECT_EQ(layout->find("accel_z")->offset, 4u);
  EXPECT_EQ(layout->find("timestamp")->offset, 8u);
  EXPECT_EQ(layout->scan_bytes, 16u);
  // An s16 then an s32: the s32 at 4; the scan padded to 4.
  layout = make_iio_scan_layout({element("a", 0, "le:s16/16>>0"), element("b", 1, "be:s32/32>>0")},
                                &error);
  ASSERT_TRUE(layout) << error;
  EXPECT_EQ(layout->find("b")->offset, 4u);
  EXPECT_EQ(layout->scan_bytes, 8u);
  // No wider element: three s16 are 6 bytes.
  layout = make_iio_scan_layout({element("x", 0, "le:s16/16>>0"), element("y", 1, "le:s16/16>>0"),
                                 element("z", 2, "le:s16/16>>0")},
                                &error);
  ASSERT_TRUE(layout) << error;
  EXPECT_EQ(layout->scan_bytes, 6u);
  EXPECT_FALSE(make_iio_scan_layout(
      {element("x", 0, "le:s16/16>>0"), element("y", 0, "le:s16/16>>0")}, &error));
  EXPECT_NE(error.find("share index 0"), std::string::npos) << error;
}

TEST(IioScanLayout, KeepsAPartialScanForTheNextRead) {
  IioScanElement x;
  x.name = "accel_x";
  x.index = 0;
  x.type = type_of("le:s16/16>>0");
  std::string error;
  auto layout = make_iio_scan_layout({x}, &error);
  ASSERT_TRUE(layout);
  const uint8_t bytes[5] = {1, 0, 2, 0, 3};
  std::vector<IioScan> out;
  EXPECT_EQ(decode_iio_scans(*layout, {}, bytes, sizeof bytes, out), 4u);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FALSE(out[0].has_accel);  // one axis is not an accelerometer reading
}

TEST(IioImu, FindsImusAndSkipsWhatIsNotOne) {
  IioEmulator emu;
  emu.add_adc("ads1015");
  emu.add_imu(EmulatedImuSpec{});
  EmulatedImuSpec split;
  split.name = "icm42688";
  split.split = true;
  emu.add_imu(split);
  const auto imus = find_iio_imus(emu);
  ASSERT_EQ(imus.size(), 2u);
  EXPECT_EQ(imus[0].name, "bmi160");
  EXPECT_EQ(imus[0].devices, std::vector<std::string>{"iio:device1"});
  EXPECT_EQ(imus[0].describe(), "bmi160: iio:device1 (accel + anglvel, 100 Hz)");
  EXPECT_EQ(imus[1].name, "icm42688");
  EXPECT_EQ(imus[1].devices, (std::vector<std::string>{"iio:device2", "iio:device3"}));
  const std::string report = format_iio_imus(imus);
  EXPECT_NE(report.find("IIO IMUs (2):"), std::string::npos) << report;
  EXPECT_NE(report.find("wearer.imu: icm42688   (or iio:device2)"), std::string::npos) << report;
  EXPECT_EQ(format_iio_imus({}),
            "IIO IMUs: none under /sys/bus/iio/devices (with accelerometer and gyroscope "
            "buffers)\n");
}

TEST(IioImu, ReadsSamplesInUnitsOnTheMonotonicClock) {
  IioEmulator emu;
  EmulatedImuSpec spec;
  spec.motion = turning;
  emu.add_imu(spec);
  IioImu imu(emu, options_for("", 200));
  const IoStatus status = imu.start();
  ASSERT_TRUE(status.ok()) << status.message;
  EXPECT_EQ(imu.info().sampling_frequency_hz, 200.0);
  const auto stats = emu.stats("bmi160");
  EXPECT_EQ(stats.timestamp_clock, "monotonic") << "the cameras' clock, not the kernel's default";
  EXPECT_TRUE(stats.buffer_enabled);

  const int64_t start = emu.now_ns();
  const auto samples = read_for(imu, emu, 500);
  ASSERT_NEAR(static_cast<double>(samples.size()), 100.0, 2.0);  // 200 Hz for 0.5 s
  for (size_t i = 0; i < samples.size(); ++i) {
    const ImuSample truth = turning(samples[i].t_ns);
    EXPECT_LT((samples[i].accel_m_s2 - truth.accel_m_s2).norm(), 0.002);  // quantised
    EXPECT_LT((samples[i].gyro_rad_s - truth.gyro_rad_s).norm(), 0.002);
    EXPECT_GT(samples[i].t_ns, start);
    EXPECT_LE(samples[i].t_ns, emu.now_ns());
    if (i > 0) {
      EXPECT_NEAR(static_cast<double>(samples[i].t_ns - samples[i - 1].t_ns), 5e6, 1.0);
    }
  }
  imu.stop();
  EXPECT_FALSE(emu.stats("bmi160").buffer_enabled);
  EXPECT_EQ(emu.stats("bmi160").open_files, 0);
}

TEST(IioImu, MergesTheTwoDevicesOfAnIcm42600) {
  IioEmulator emu;
  EmulatedImuSpec spec;
  spec.name = "icm42688";
  spec.split = true;
  spec.rates_hz = {100, 200};
  // The accelerometer changes linearly in time, so its interpolation at a gyro scan is exact.
  spec.motion = [](int64_t t_ns) {
    ImuSample s = turning(t_ns);
    s.accel_m_s2.x() = 1.0 + 2.0 * static_cast<double>(t_ns % 1'000'000'000) * 1e-9;
    return s;
  };
  emu.add_imu(spec);
  IioImu imu(emu, options_for("icm42688", 200));
  ASSERT_TRUE(imu.start().ok());
  emu.advance(3'000'000);  // desynchronise the read from the scans
  const auto samples = read_for(imu, emu, 400);
  ASSERT_GT(samples.size(), 70u);
  for (const ImuSample& s : samples) {
    const ImuSample truth = spec.motion(s.t_ns);
    EXPECT_NEAR(s.accel_m_s2.x(), truth.accel_m_s2.x(), 0.01);
    EXPECT_LT((s.gyro_rad_s - truth.gyro_rad_s).norm(), 0.002);
  }
}

TEST(IioImu, SetsTheTriggerAndReadsLegacyLayoutsAndPerAxisScales) {
  IioEmulator emu;
  EmulatedImuSpec spec;
  spec.name = "mpu6050";
  spec.legacy_layout = true;
  spec.needs_trigger = true;
  spec.per_axis_scale = true;
  spec.accel_type = "be:s16/16>>0";
  spec.gyro_type = "be:s16/16>>0";
  emu.add_imu(spec);
  IioImu imu(emu);
  IoStatus status = imu.start();
  ASSERT_TRUE(status.ok()) << status.message;
  const auto samples = read_for(imu, emu, 200);
  ASSERT_GT(samples.size(), 15u);
  EXPECT_NEAR(samples.back().accel_m_s2.z(), kGravity, 0.002);
}

TEST(IioImu, NamesTheFileOfABadAttribute) {
  struct Case {
    const char* attribute;
    const char* text;
    const char* expected;
  };
  for (const Case& c :
       {Case{"in_accel_scale", "0", "in_accel_scale': '0' is not a positive scale"},
        Case{"in_anglvel_scale", "fast", "in_anglvel_scale': 'fast'"},
        Case{"buffer0/in_accel_y_type", "le:s16/8>>0", "in_accel_y_type': scan type"},
        Case{"buffer0/in_timestamp_type", "le:s32/32>>0", "a timestamp is 64 bits"}}) {
    IioEmulator emu;
    emu.add_imu(EmulatedImuSpec{});
    emu.set_attribute("bmi160", c.attribute, c.text);
    IioImu imu(emu);
    const IoStatus status = imu.start();
    EXPECT_FALSE(status.ok()) << c.attribute;
    EXPECT_NE(status.message.find(c.expected), std::string::npos) << status.message;
    EXPECT_NE(status.message.find("/sys/bus/iio/devices/iio:device0"), std::string::npos)
        << status.message;
    EXPECT_FALSE(emu.stats("bmi160").buffer_enabled) << "nothing left half set up";
  }
}

TEST(IioImu, SaysWhatItFoundWhenTheAskedForImuIsMissing) {
  IioEmulator emu;
  IioImu none(emu);
  IoStatus status = none.start();
  EXPECT_EQ(status.err, ENODEV);
  EXPECT_NE(status.message.find("no IIO IMU under '/sys/bus/iio/devices'"), std::string::npos)
      << status.message;
  emu.add_imu(EmulatedImuSpec{});
  IioImu other(emu, options_for("lsm6dso", 200));
  status = other.start();
  EXPECT_NE(status.message.find("no IIO IMU 'lsm6dso'"), std::string::npos) << status.message;
  EXPECT_NE(status.message.find("found: bmi160: iio:device0"), std::string::npos) << status.message;
}

TEST(IioImu, RefusesAKernelThatCannotStampOnTheCamerasClock) {
  IioEmulator emu;
  EmulatedImuSpec old_kernel;
  old_kernel.has_timestamp_clock = false;
  emu.add_imu(old_kernel);
  IioImu imu(emu);
  const IoStatus status = imu.start();
  EXPECT_NE(status.message.find("current_timestamp_clock"), std::string::npos) << status.message;
}

TEST(IioImu, ASecondReaderOfTheSameDeviceIsTold) {
  IioEmulator emu;
  emu.add_imu(EmulatedImuSpec{});
  IioImu first(emu);
  ASSERT_TRUE(first.start().ok());
  IioImu second(emu);
  const IoStatus status = second.start();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message.find("'/dev/iio:device0': cannot open: Device or resource busy"),
            std::string::npos)
      << status.message;
}

TEST(IioImu, AnUnplugIsReportedAndAReplugResumes) {
  IioEmulator emu;
  emu.add_imu(EmulatedImuSpec{});
  IioImu imu(emu);
  ASSERT_TRUE(imu.start().ok());
  ASSERT_FALSE(read_for(imu, emu, 100).empty());
  emu.unplug("bmi160");
  std::vector<ImuSample> out;
  IoStatus status = imu.read(10, out);
  EXPECT_TRUE(status.device_lost());
  EXPECT_NE(status.message.find("'/dev/iio:device0': the device is gone"), std::string::npos)
      << status.message;
  EXPECT_FALSE(imu.started());
  EXPECT_TRUE(imu.start().device_lost()) << "still gone";
  emu.replug("bmi160");  // the kernel gives it a new number
  status = imu.start();
  ASSERT_TRUE(status.ok()) << status.message;
  EXPECT_EQ(imu.info().devices.front(), "iio:device1");
  EXPECT_FALSE(read_for(imu, emu, 100).empty());
}

TEST(IioImu, AStallGivesNoSamplesAndGarbageAndRepeatedTimesAreRejected) {
  IioEmulator emu;
  emu.add_imu(EmulatedImuSpec{});
  IioImu imu(emu);
  ASSERT_TRUE(imu.start().ok());
  ASSERT_FALSE(read_for(imu, emu, 100).empty());
  emu.stall("bmi160", true);
  EXPECT_TRUE(read_for(imu, emu, 200).empty());
  emu.stall("bmi160", false);
  EXPECT_FALSE(read_for(imu, emu, 100).empty());

  const uint64_t rejected = imu.stats().rejected;
  emu.garbage("bmi160", 5);
  auto samples = read_for(imu, emu, 200);
  EXPECT_EQ(imu.stats().rejected, rejected + 5);
  for (const ImuSample& s : samples)
    EXPECT_NEAR(s.accel_m_s2.norm(), kGravity, 0.01);

  emu.repeat_timestamps("bmi160", 3);
  samples = read_for(imu, emu, 200);
  EXPECT_EQ(imu.stats().rejected, rejected + 8);
  for (size_t i = 1; i < samples.size(); ++i)
    EXPECT_GT(samples[i].t_ns, samples[i - 1].t_ns);
}
