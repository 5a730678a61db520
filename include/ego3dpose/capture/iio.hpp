#pragma once
// A 6-axis IMU through the Linux Industrial I/O (IIO) ABI (issue 35), as the kernel's
// inv_mpu6050, bmi160 and inv_icm42600 drivers expose one:
//
//   /sys/bus/iio/devices/iio:deviceN/name                 "mpu6050", "bmi160", "icm42688-gyro"
//   .../in_accel_scale, in_anglvel_scale                  raw → m/s² and rad/s (ABI units)
//   .../in_accel_x_raw ... (not read: the buffer is)      per-axis scales and offsets honoured
//   .../sampling_frequency (or in_accel_/in_anglvel_)      the output data rate asked for
//   .../current_timestamp_clock                           set to "monotonic": the V4L2 clock
//   .../buffer0/ (kernel ≥ 5.11) or buffer/ + scan_elements/ (older):
//       in_accel_x_en, _index, _type ("le:s16/16>>0")    which channels a scan carries, and how
//       in_timestamp_en ...                              the kernel's time of each scan
//       length, enable
//   .../trigger/current_trigger                           a data-ready trigger, where the driver
//   has one /dev/iio:deviceN                                      read(): whole scans
//
// One device carries both sensors (mpu6050, bmi160), or two do (icm42600: "<chip>-accel" and
// "<chip>-gyro"), whose scans are merged on their timestamps (each gyro scan takes the
// accelerometer interpolated at its time).
//
// Errors are values (IoStatus) that name the device or attribute file and the problem.
//
// Thread contract: an IioImu is thread-bound; the parsing functions are pure.

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <ego3dpose/capture/v4l2_device.hpp>
#include <ego3dpose/core/imu.hpp>

namespace ego3dpose::capture {

class IioSyscalls;

inline constexpr const char* kIioDevicesDir = "/sys/bus/iio/devices";

// One scan element's storage, as its `_type` attribute says: [be|le]:[s|u]bits/storagebits
// [Xrepeat][>>shift].
struct IioScanType {
  bool big_endian = false;
  bool is_signed = true;
  int bits = 16;
  int storage_bits = 16;
  int repeat = 1;
  int shift = 0;

  int storage_bytes() const { return storage_bits / 8 * repeat; }
};
// nullopt with `error` set for anything else (bits > storage bits, storage not 8/16/32/64, ...).
std::optional<IioScanType> parse_iio_scan_type(const std::string& text, std::string* error);
// The element's integer value at `bytes` (storage_bytes() of them), before scale and offset.
int64_t decode_iio_element(const IioScanType& type, const uint8_t* bytes);

// Where each enabled element sits in a scan: in index order, each aligned to its own size, the
// scan padded to its largest element (the kernel's iio_compute_scan_bytes).
struct IioScanElement {
  std::string name;  // "accel_x", "anglvel_z", "timestamp", "temp"
  int index = 0;
  IioScanType type;
  size_t offset = 0;
};
struct IioScanLayout {
  std::vector<IioScanElement> elements;  // ascending index
  size_t scan_bytes = 0;
  // The element called `name`, or nullptr.
  const IioScanElement* find(const std::string& name) const;
};
// Sorts by index and places them; an error for a repeated index or a bad type.
std::optional<IioScanLayout> make_iio_scan_layout(std::vector<IioScanElement> elements,
                                                  std::string* error);

// What a scan of one device carried, in ABI units (m/s², rad/s), with the kernel's timestamp.
struct IioScan {
  int64_t t_ns = 0;
  bool has_accel = false;
  bool has_gyro = false;
  Eigen::Vector3d accel_m_s2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_rad_s = Eigen::Vector3d::Zero();
};
// Per-axis raw → units: (raw + offset) · scale, for accel x, y, z then anglvel x, y, z.
struct IioChannelScales {
  double accel_scale[3] = {1, 1, 1};
  double accel_offset[3] = {0, 0, 0};
  double gyro_scale[3] = {1, 1, 1};
  double gyro_offset[3] = {0, 0, 0};
};
// Decodes whole scans from `bytes` (a read()'s result; a trailing partial scan is left for the
// caller to prepend to the next read). Returns how many bytes were consumed.
size_t decode_iio_scans(const IioScanLayout& layout, const IioChannelScales& scales,
                        const uint8_t* bytes, size_t size, std::vector<IioScan>& out);

// An IMU found in sysfs.
struct IioImuInfo {
  std::string name;                    // the driver's name without "-accel"/"-gyro": "bmi160"
  std::vector<std::string> devices;    // "iio:device0" (both sensors) or accel's then gyro's
  double sampling_frequency_hz = 0.0;  // now set (the accelerometer's), 0 when not readable
  // `probe`'s line: "bmi160: iio:device0 (accel + anglvel, 100 Hz)".
  std::string describe() const;
};
// IMUs with accelerometer and gyroscope buffer channels under `devices_dir`, by device number.
// Devices that are not IMUs (an ADC, a light sensor, a lone accelerometer) are skipped.
std::vector<IioImuInfo> find_iio_imus(IioSyscalls& sys,
                                      const std::string& devices_dir = kIioDevicesDir);

// `ego3dpose probe`'s section: one IMU a line and how to pick it (wearer.imu), or a line that
// says none was found and where it looked.
std::string format_iio_imus(const std::vector<IioImuInfo>& imus,
                            const std::string& devices_dir = kIioDevicesDir);

struct IioImuOptions {
  // "" (the first IMU found), an IIO device ("iio:device2") or a driver name ("bmi160").
  std::string device;
  double rate_hz = 200.0;  // asked for where the driver has a writable sampling_frequency
  int buffer_scans = 256;  // the kernel buffer's length (scans)
  std::string devices_dir = kIioDevicesDir;
  std::string dev_dir = "/dev";
  // Samples beyond these are garbage (a loose bus, a wrong scale), not motion: rejected, counted.
  double max_accel_m_s2 = 16 * kGravity;
  double max_gyro_rad_s = 40.0;  // ~2300°/s, above any head
};

class IioImu {
 public:
  explicit IioImu(IioSyscalls& sys, IioImuOptions options = {});
  ~IioImu();  // disables the buffers it enabled
  IioImu(const IioImu&) = delete;
  IioImu& operator=(const IioImu&) = delete;

  // Finds the device, sets the timestamp clock, rate and scan elements, enables the buffer and
  // opens the character device(s). After a failure or an unplug, start() again retries.
  IoStatus start();
  void stop();
  bool started() const { return !streams_.empty(); }
  const IioImuInfo& info() const { return info_; }

  // Waits up to `timeout_ms` for samples and appends what has arrived, in time order, in the
  // device's IMU frame (the sensor's axes). A lost device gives device_lost(); call start().
  IoStatus read(int timeout_ms, std::vector<ImuSample>& out);

  struct Stats {
    uint64_t samples = 0;
    uint64_t rejected = 0;  // beyond the garbage limits, not after the last, or NaN
  };
  const Stats& stats() const { return stats_; }

 private:
  struct Stream {
    std::string device;  // "iio:device0"
    std::string buffer_dir;
    int fd = -1;
    IioScanLayout layout;
    IioChannelScales scales;
    std::vector<uint8_t> pending;  // a partial scan left by the last read
    bool enabled_by_us = false;
  };
  IoStatus open_stream(const std::string& device, bool want_accel, bool want_gyro, Stream& out);
  void emit(std::vector<IioScan>& accel, std::vector<IioScan>& gyro, std::vector<ImuSample>& out);
  bool plausible(const ImuSample& sample) const;

  IioSyscalls& sys_;
  IioImuOptions options_;
  IioImuInfo info_;
  std::vector<Stream> streams_;
  // Two-device IMUs: accelerometer scans kept until the gyro scans they bracket arrive.
  std::deque<IioScan> accel_history_;
  std::deque<IioScan> gyro_waiting_;
  int64_t last_t_ns_ = 0;
  Stats stats_;
};

}  // namespace ego3dpose::capture
