#pragma once
// An emulated kernel with IIO IMUs at the IioSyscalls boundary (issue 35), for tests and
// `ego3dpose soak`: the sysfs tree of capture/iio.hpp's header and the buffer's character device,
// with the IIO core's rules for the calls the reader makes:
//
//   - attributes read as text with a newline; a write the attribute refuses is EINVAL
//     (an unknown clock, a rate not in sampling_frequency_available, a trigger that does not
//     exist), and scan elements, the trigger and the length are EBUSY while the buffer is enabled;
//   - enable=1 is EINVAL with no scan element on, or with a trigger-driven driver and no trigger;
//   - one reader at a time on /dev/iio:deviceN (EBUSY), read() hands out whole scans only, EAGAIN
//     when none is ready (non-blocking), EINVAL for a buffer smaller than one scan;
//   - a full kernel buffer drops new scans (counted);
//   - scans are stamped with the clock current_timestamp_clock names (realtime by default,
//     as the kernel's, so a reader that forgets to set monotonic sees times ~56 years off);
//   - after unplug(), every call on an open file is ENODEV and poll() says POLLERR | POLLHUP,
//     the sysfs directory is gone; replug() brings it back (a new device number, as the kernel
//     gives).
//
// Scans are produced on a virtual CLOCK_MONOTONIC at the chosen rate from a motion function in
// the IMU's frame, quantised by the scale; poll() moves the clock to the next scan instead of
// sleeping. With EmulatorClock::kReal the clock is CLOCK_MONOTONIC and poll() really waits.
//
// Thread contract: thread-safe (one mutex).

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <ego3dpose/capture/iio_syscalls.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/core/imu.hpp>

namespace ego3dpose::capture {

struct EmulatedImuSpec {
  // "bmi160" or "mpu6050": one device with both sensors; with `split`, two devices named
  // "<name>-accel" and "<name>-gyro" (inv_icm42600).
  std::string name = "bmi160";
  bool split = false;
  bool legacy_layout = false;   // buffer/ + scan_elements/ (before Linux 5.11) instead of buffer0/
  bool needs_trigger = false;   // mpu6050/bmi160 style: a "<name>-devN" trigger to set
  bool per_axis_scale = false;  // in_accel_x_scale ... instead of in_accel_scale
  bool has_timestamp_clock = true;
  std::string accel_type = "le:s16/16>>0";
  std::string gyro_type = "le:s16/16>>0";
  double accel_scale = 0.000598;  // m/s² per LSB (±2 g on 16 bits)
  double gyro_scale = 0.001065;   // rad/s per LSB (±2000 °/s on 16 bits)
  std::vector<double> rates_hz{100, 200, 400};
  double rate_hz = 100;            // the driver's default
  bool extra_temp_channel = true;  // an in_temp scan element, on at start
  // What the unit measures at a time (its own axes): default at rest, z up.
  std::function<ImuSample(int64_t t_ns)> motion;
};

class IioEmulator : public IioSyscalls {
 public:
  explicit IioEmulator(EmulatorClock clock = EmulatorClock::kVirtual,
                       int64_t start_ns = 1'000'000'000);
  ~IioEmulator() override;

  // Plugs an IMU in; its device(s) take the next free numbers. Returns the first device entry.
  std::string add_imu(EmulatedImuSpec spec);
  // A device that is not an IMU (an ADC with a buffer of voltages), to be skipped.
  void add_adc(const std::string& name);

  int64_t now_ns() const;
  void advance(int64_t ns);

  // --- faults, by the spec's name
  void unplug(const std::string& name);
  void replug(const std::string& name);
  void stall(const std::string& name, bool stalled);  // no scans while stalled
  // The next `scans` scans carry full-scale values on every axis (a loose bus).
  void garbage(const std::string& name, int scans);
  // The next `scans` scans repeat the last timestamp (non-monotonic for the reader).
  void repeat_timestamps(const std::string& name, int scans);
  // Later scans' timestamps move by `delta_ns` (negative: back in time).
  void jump_timestamps(const std::string& name, int64_t delta_ns);
  // Makes an attribute of the named IMU's (first) device read as `text` (a bad scale).
  void set_attribute(const std::string& name, const std::string& attribute,
                     const std::string& text);

  struct Stats {
    uint64_t scans_produced = 0;
    uint64_t scans_dropped_full = 0;
    int open_files = 0;
    bool buffer_enabled = false;
    std::string timestamp_clock;
  };
  Stats stats(const std::string& name);  // brings the devices up to the current time first

  // --- IioSyscalls
  int open(const char* path, int flags) override;
  int close(int fd) override;
  ssize_t read(int fd, void* buffer, size_t count) override;
  ssize_t write(int fd, const void* buffer, size_t count) override;
  int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override;
  int64_t monotonic_ns() override;
  std::vector<std::string> list_directory(const std::string& path) override;

  struct Device;  // internal

 private:
  struct Imu;
  struct File {
    std::shared_ptr<Device> device;
    std::string attribute;   // empty: the character device
    bool read_done = false;  // an attribute reads once, then 0 bytes (end of file)
  };
  Imu& imu(const std::string& name);
  void plug_locked(Imu& imu);
  // Produces every scan due up to now_ns_ into the enabled buffers.
  void produce_locked();
  void sync_clock_locked() const;
  int64_t next_scan_locked() const;
  bool ready_locked(const File& file) const;
  std::shared_ptr<Device> device_of_path_locked(const std::string& path, std::string* rest) const;
  int write_locked(Device& device, const std::string& attribute, const std::string& value);

  mutable std::mutex mutex_;
  bool real_clock_ = false;
  mutable int64_t now_ns_;
  int next_number_ = 0;
  int next_fd_ = 300;
  std::map<std::string, std::unique_ptr<Imu>> imus_;
  std::map<int, std::shared_ptr<Device>> devices_;  // plugged, by device number
  std::map<int, File> files_;
  std::map<std::string, std::string> triggers_;  // "trigger0" → its name
};

}  // namespace ego3dpose::capture
