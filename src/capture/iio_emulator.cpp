#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <set>
#include <stdexcept>
#include <thread>

#include <fcntl.h>
#include <fmt/format.h>

#include <ego3dpose/capture/iio.hpp>
#include <ego3dpose/capture/iio_emulator.hpp>
#include <ego3dpose/core/clock.hpp>

namespace ego3dpose::capture {
namespace {

constexpr const char* kRoot = "/sys/bus/iio/devices";
constexpr const char* kDev = "/dev/";
// CLOCK_REALTIME minus CLOCK_MONOTONIC, as on a machine booted in 2026.
constexpr int64_t kRealtimeOffsetNs = 1'798'000'000'000'000'000;

int fail(int err) {
  errno = err;
  return -1;
}

bool parse_long(const std::string& text, long& out) {
  char* end = nullptr;
  out = std::strtol(text.c_str(), &end, 10);
  return end != text.c_str() && *end == '\0';
}

std::string strip_newline(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' '))
    text.pop_back();
  return text;
}

// The raw integer an axis reads for `value` units, saturated to the type's range.
int64_t quantise(double value, double scale, const IioScanType& type) {
  const double raw = std::round(value / scale);
  const double top =
      type.is_signed ? std::ldexp(1.0, type.bits - 1) - 1 : std::ldexp(1.0, type.bits) - 1;
  const double bottom = type.is_signed ? -std::ldexp(1.0, type.bits - 1) : 0.0;
  return static_cast<int64_t>(std::clamp(raw, bottom, top));
}

void encode(const IioScanType& type, int64_t value, uint8_t* out) {
  const int n = type.storage_bits / 8;
  uint64_t bits = static_cast<uint64_t>(value);
  if (type.bits < 64) bits &= (uint64_t{1} << type.bits) - 1;
  bits <<= type.shift;
  for (int i = 0; i < n; ++i) {
    const uint8_t byte = static_cast<uint8_t>(bits >> (8 * i));
    out[type.big_endian ? n - 1 - i : i] = byte;
  }
}

}  // namespace

struct IioEmulator::Imu {
  EmulatedImuSpec spec;
  std::vector<std::shared_ptr<Device>> devices;
  bool plugged = false;
  bool stalled = false;
  int garbage = 0;
  int repeat = 0;
  int64_t jump_ns = 0;
};

struct IioEmulator::Device {
  Imu* imu = nullptr;  // nullptr: an ADC
  int number = 0;
  std::string entry;
  bool accel = false;
  bool gyro = false;
  bool plugged = true;
  std::string buffer_dir;                         // "buffer0" or "buffer"
  std::string scan_dir;                           // "buffer0" or "scan_elements"
  std::map<std::string, std::string> attributes;  // relative path → text (no newline)
  std::set<std::string> writable;
  bool enabled = false;
  IioScanLayout layout;
  std::deque<std::vector<uint8_t>> fifo;
  size_t length = 256;
  int64_t next_scan_ns = 0;
  int64_t last_stamp_ns = 0;
  int readers = 0;
  uint64_t produced = 0;
  uint64_t dropped = 0;

  double rate_hz() const {
    for (const char* key :
         {"in_accel_sampling_frequency", "in_anglvel_sampling_frequency", "sampling_frequency"}) {
      auto it = attributes.find(key);
      if (it != attributes.end()) return std::strtod(it->second.c_str(), nullptr);
    }
    return 100.0;
  }
  int64_t period_ns() const { return static_cast<int64_t>(std::llround(1e9 / rate_hz())); }
};

IioEmulator::IioEmulator(EmulatorClock clock, int64_t start_ns)
    : real_clock_(clock == EmulatorClock::kReal),
      now_ns_(clock == EmulatorClock::kReal ? monotonic_now_ns() : start_ns) {}

IioEmulator::~IioEmulator() = default;

void IioEmulator::sync_clock_locked() const {
  if (real_clock_) now_ns_ = std::max(now_ns_, monotonic_now_ns());
}

int64_t IioEmulator::now_ns() const {
  std::lock_guard lock(mutex_);
  sync_clock_locked();
  return now_ns_;
}

void IioEmulator::advance(int64_t ns) {
  std::lock_guard lock(mutex_);
  if (real_clock_) throw std::logic_error("IioEmulator::advance on the real clock");
  now_ns_ += ns;
  produce_locked();
}

std::string IioEmulator::add_imu(EmulatedImuSpec spec) {
  std::lock_guard lock(mutex_);
  if (!spec.motion) {
    spec.motion = [](int64_t t_ns) {
      ImuSample at_rest;
      at_rest.t_ns = t_ns;
      at_rest.accel_m_s2 = Eigen::Vector3d(0, 0, kGravity);
      return at_rest;
    };
  }
  const std::string name = spec.name;
  if (imus_.count(name)) throw std::logic_error("IioEmulator: two IMUs named " + name);
  auto imu = std::make_unique<Imu>();
  imu->spec = std::move(spec);
  Imu& ref = *imu;
  imus_[name] = std::move(imu);
  plug_locked(ref);
  return ref.devices.front()->entry;
}

void IioEmulator::plug_locked(Imu& imu) {
  const EmulatedImuSpec& spec = imu.spec;
  imu.devices.clear();
  const int parts = spec.split ? 2 : 1;
  for (int part = 0; part < parts; ++part) {
    auto device = std::make_shared<Device>();
    device->imu = &imu;
    device->number = next_number_++;
    device->entry = fmt::format("iio:device{}", device->number);
    device->accel = !spec.split || part == 0;
    device->gyro = !spec.split || part == 1;
    device->buffer_dir = spec.legacy_layout ? "buffer" : "buffer0";
    device->scan_dir = spec.legacy_layout ? "scan_elements" : "buffer0";
    auto& a = device->attributes;
    a["name"] = spec.split ? spec.name + (part == 0 ? "-accel" : "-gyro") : spec.name;
    if (spec.has_timestamp_clock) {
      a["current_timestamp_clock"] = "realtime";
      device->writable.insert("current_timestamp_clock");
    }
    a["sampling_frequency"] = fmt::format("{:g}", spec.rate_hz);
    device->writable.insert("sampling_frequency");
    std::string available;
    for (double r : spec.rates_hz)
      available += (available.empty() ? "" : " ") + fmt::format("{:g}", r);
    a["sampling_frequency_available"] = available;
    int index = 0;
    auto add_element = [&](const std::string& element, const std::string& type, bool on) {
      const std::string base = device->scan_dir + "/in_" + element;
      a[base + "_en"] = on ? "1" : "0";
      a[base + "_index"] = std::to_string(index++);
      a[base + "_type"] = type;
      device->writable.insert(base + "_en");
    };
    for (const auto& [kind, on, type, scale] :
         {std::tuple{std::string("accel"), device->accel, spec.accel_type, spec.accel_scale},
          std::tuple{std::string("anglvel"), device->gyro, spec.gyro_type, spec.gyro_scale}}) {
      if (!on) continue;
      for (const char* axis : {"x", "y", "z"}) {
        add_element(kind + "_" + axis, type, false);
        if (spec.per_axis_scale)
          a[fmt::format("in_{}_{}_scale", kind, axis)] = fmt::format("{:.9g}", scale);
        a[fmt::format("in_{}_{}_raw", kind, axis)] = "0";
      }
      if (!spec.per_axis_scale) a["in_" + kind + "_scale"] = fmt::format("{:.9g}", scale);
    }
    if (spec.extra_temp_channel) add_element("temp", "le:s16/16>>0", true);
    add_element("timestamp", "le:s64/64>>0", false);
    a[device->buffer_dir + "/enable"] = "0";
    a[device->buffer_dir + "/length"] = "256";
    device->writable.insert(device->buffer_dir + "/enable");
    device->writable.insert(device->buffer_dir + "/length");
    if (spec.needs_trigger) {
      a["trigger/current_trigger"] = "";
      device->writable.insert("trigger/current_trigger");
      triggers_[fmt::format("trigger{}", device->number)] =
          fmt::format("{}-dev{}", a["name"], device->number);
    }
    devices_[device->number] = device;
    imu.devices.push_back(device);
  }
  imu.plugged = true;
}

void IioEmulator::add_adc(const std::string& name) {
  std::lock_guard lock(mutex_);
  auto device = std::make_shared<Device>();
  device->number = next_number_++;
  device->entry = fmt::format("iio:device{}", device->number);
  device->buffer_dir = "buffer0";
  device->scan_dir = "buffer0";
  device->attributes["name"] = name;
  for (int channel = 0; channel < 4; ++channel) {
    const std::string base = fmt::format("buffer0/in_voltage{}", channel);
    device->attributes[base + "_en"] = "0";
    device->attributes[base + "_index"] = std::to_string(channel);
    device->attributes[base + "_type"] = "le:u12/16>>0";
  }
  device->attributes["buffer0/enable"] = "0";
  devices_[device->number] = device;
}

IioEmulator::Imu& IioEmulator::imu(const std::string& name) {
  auto it = imus_.find(name);
  if (it == imus_.end()) throw std::logic_error("IioEmulator: no IMU named " + name);
  return *it->second;
}

void IioEmulator::unplug(const std::string& name) {
  std::lock_guard lock(mutex_);
  Imu& u = imu(name);
  for (auto& device : u.devices) {
    device->plugged = false;
    device->enabled = false;
    devices_.erase(device->number);
    triggers_.erase(fmt::format("trigger{}", device->number));
  }
  u.plugged = false;
}

void IioEmulator::replug(const std::string& name) {
  std::lock_guard lock(mutex_);
  Imu& u = imu(name);
  if (!u.plugged) plug_locked(u);
}

void IioEmulator::stall(const std::string& name, bool stalled) {
  std::lock_guard lock(mutex_);
  produce_locked();
  Imu& u = imu(name);
  u.stalled = stalled;
  if (!stalled) {
    for (auto& device : u.devices)
      device->next_scan_ns = std::max(device->next_scan_ns, now_ns_);
  }
}

void IioEmulator::garbage(const std::string& name, int scans) {
  std::lock_guard lock(mutex_);
  produce_locked();
  imu(name).garbage = scans;
}

void IioEmulator::repeat_timestamps(const std::string& name, int scans) {
  std::lock_guard lock(mutex_);
  produce_locked();
  imu(name).repeat = scans;
}

void IioEmulator::jump_timestamps(const std::string& name, int64_t delta_ns) {
  std::lock_guard lock(mutex_);
  produce_locked();
  imu(name).jump_ns += delta_ns;
}

void IioEmulator::set_attribute(const std::string& name, const std::string& attribute,
                                const std::string& text) {
  std::lock_guard lock(mutex_);
  imu(name).devices.front()->attributes[attribute] = text;
}

IioEmulator::Stats IioEmulator::stats(const std::string& name) {
  std::lock_guard lock(mutex_);
  sync_clock_locked();
  produce_locked();
  Stats out;
  for (auto& device : imu(name).devices) {
    out.scans_produced += device->produced;
    out.scans_dropped_full += device->dropped;
    out.open_files += device->readers;
    out.buffer_enabled = out.buffer_enabled || device->enabled;
    auto it = device->attributes.find("current_timestamp_clock");
    if (it != device->attributes.end()) out.timestamp_clock = it->second;
  }
  for (const auto& [fd, file] : files_) {
    if (file.device && file.device->imu == &imu(name) && !file.attribute.empty()) ++out.open_files;
  }
  return out;
}

void IioEmulator::produce_locked() {
  for (auto& [number, device] : devices_) {
    if (!device->imu || !device->enabled) continue;
    Imu& u = *device->imu;
    const int64_t period = device->period_ns();
    while (device->next_scan_ns <= now_ns_) {
      const int64_t t = device->next_scan_ns;
      device->next_scan_ns += period;
      if (u.stalled) continue;
      ImuSample truth = u.spec.motion(t);
      const bool garbage = u.garbage > 0;
      std::vector<uint8_t> scan(device->layout.scan_bytes, 0);
      for (const IioScanElement& element : device->layout.elements) {
        int64_t value = 0;
        const std::string& n = element.name;
        const int axis = n.empty() ? 0 : n.back() - 'x';
        if (n.rfind("accel_", 0) == 0 || n.rfind("anglvel_", 0) == 0) {
          const bool accel = n[1] == 'c';
          const double units = accel ? truth.accel_m_s2[axis] : truth.gyro_rad_s[axis];
          const double scale = accel ? u.spec.accel_scale : u.spec.gyro_scale;
          value = garbage ? quantise(1e9, 1.0, element.type) : quantise(units, scale, element.type);
        } else if (n == "temp") {
          value = 2500;
        } else if (n == "timestamp") {
          int64_t stamp = t + u.jump_ns;
          if (u.repeat > 0 && device->produced > 0) {
            stamp = device->last_stamp_ns;
            --u.repeat;
          }
          device->last_stamp_ns = stamp;
          value = stamp + (device->attributes["current_timestamp_clock"] == "monotonic"
                               ? 0
                               : kRealtimeOffsetNs);
        }
        encode(element.type, value, scan.data() + element.offset);
      }
      if (garbage && device == u.devices.back()) --u.garbage;
      ++device->produced;
      if (device->fifo.size() >= device->length) {
        ++device->dropped;  // a full kfifo drops what is new
        continue;
      }
      device->fifo.push_back(std::move(scan));
    }
  }
}

int64_t IioEmulator::next_scan_locked() const {
  int64_t next = INT64_MAX;
  for (const auto& [number, device] : devices_) {
    if (device->imu && device->enabled && !device->imu->stalled)
      next = std::min(next, device->next_scan_ns);
  }
  return next;
}

std::shared_ptr<IioEmulator::Device> IioEmulator::device_of_path_locked(const std::string& path,
                                                                        std::string* rest) const {
  const std::string root = std::string(kRoot) + "/";
  std::string entry;
  if (path.rfind(root, 0) == 0) {
    const std::string inside = path.substr(root.size());
    const size_t slash = inside.find('/');
    entry = inside.substr(0, slash);
    if (rest) *rest = slash == std::string::npos ? "" : inside.substr(slash + 1);
  } else if (path.rfind(kDev, 0) == 0) {
    entry = path.substr(std::strlen(kDev));
    if (rest) rest->clear();
  } else {
    return nullptr;
  }
  for (const auto& [number, device] : devices_) {
    if (device->entry == entry) return device;
  }
  return nullptr;
}

int IioEmulator::open(const char* path_c, int flags) {
  std::lock_guard lock(mutex_);
  const std::string path = path_c;
  std::string rest;
  const int mode = flags & O_ACCMODE;
  // A trigger's name.
  const std::string root = std::string(kRoot) + "/";
  for (const auto& [entry, name] : triggers_) {
    if (path == root + entry + "/name") {
      if (mode != O_RDONLY) return fail(EACCES);
      auto holder = std::make_shared<Device>();
      holder->attributes["name"] = name;
      files_[next_fd_] = File{holder, "name"};
      return next_fd_++;
    }
  }
  auto device = device_of_path_locked(path, &rest);
  if (!device) return fail(ENOENT);
  if (path.rfind(kDev, 0) == 0) {
    if (!device->imu) return fail(ENOENT);
    if (device->readers > 0) return fail(EBUSY);
    ++device->readers;
    files_[next_fd_] = File{device, ""};
    return next_fd_++;
  }
  // The legacy names of buffer0's attributes, which kernels since 5.11 keep.
  if (device->buffer_dir == "buffer0") {
    for (const char* legacy : {"buffer/", "scan_elements/"}) {
      if (rest.rfind(legacy, 0) == 0) rest = "buffer0/" + rest.substr(std::strlen(legacy));
    }
  }
  if (!device->attributes.count(rest)) return fail(ENOENT);
  if (mode != O_RDONLY && !device->writable.count(rest)) return fail(EACCES);
  files_[next_fd_] = File{device, rest};
  return next_fd_++;
}

int IioEmulator::close(int fd) {
  std::lock_guard lock(mutex_);
  auto it = files_.find(fd);
  if (it == files_.end()) return fail(EBADF);
  if (it->second.attribute.empty()) --it->second.device->readers;
  files_.erase(it);
  return 0;
}

ssize_t IioEmulator::read(int fd, void* buffer, size_t count) {
  std::lock_guard lock(mutex_);
  auto it = files_.find(fd);
  if (it == files_.end()) return fail(EBADF);
  File& file = it->second;
  Device& device = *file.device;
  if (!file.attribute.empty()) {
    if (file.read_done) return 0;
    if (!device.plugged) return fail(ENODEV);
    const std::string text = device.attributes[file.attribute] + "\n";
    const size_t n = std::min(count, text.size());
    std::memcpy(buffer, text.data(), n);
    file.read_done = true;
    return static_cast<ssize_t>(n);
  }
  if (!device.plugged) return fail(ENODEV);
  sync_clock_locked();
  produce_locked();
  if (!device.enabled) return 0;
  if (count < device.layout.scan_bytes) return fail(EINVAL);
  if (device.fifo.empty()) return fail(EAGAIN);
  size_t written = 0;
  auto* out = static_cast<uint8_t*>(buffer);
  while (!device.fifo.empty() && count - written >= device.layout.scan_bytes) {
    std::memcpy(out + written, device.fifo.front().data(), device.layout.scan_bytes);
    written += device.layout.scan_bytes;
    device.fifo.pop_front();
  }
  return static_cast<ssize_t>(written);
}

ssize_t IioEmulator::write(int fd, const void* buffer, size_t count) {
  std::lock_guard lock(mutex_);
  auto it = files_.find(fd);
  if (it == files_.end()) return fail(EBADF);
  File& file = it->second;
  if (file.attribute.empty()) return fail(EINVAL);
  if (!file.device->plugged) return fail(ENODEV);
  const std::string value = strip_newline(std::string(static_cast<const char*>(buffer), count));
  const int result = write_locked(*file.device, file.attribute, value);
  if (result < 0) return result;
  return static_cast<ssize_t>(count);
}

int IioEmulator::write_locked(Device& device, const std::string& attribute,
                              const std::string& value) {
  auto& a = device.attributes;
  const bool is_enable = attribute == device.buffer_dir + "/enable";
  if (device.enabled && !is_enable &&
      (attribute.size() > 3 && attribute.compare(attribute.size() - 3, 3, "_en") == 0))
    return fail(EBUSY);
  if (device.enabled &&
      (attribute == "trigger/current_trigger" || attribute == device.buffer_dir + "/length" ||
       attribute == "current_timestamp_clock"))
    return fail(EBUSY);
  if (is_enable) {
    long on = 0;
    if (!parse_long(value, on) || (on != 0 && on != 1)) return fail(EINVAL);
    if (on == 0) {
      device.enabled = false;
      device.fifo.clear();
      a[attribute] = "0";
      return 0;
    }
    if (device.enabled) return 0;
    if (device.imu && device.imu->spec.needs_trigger && a["trigger/current_trigger"].empty())
      return fail(EINVAL);
    std::vector<IioScanElement> elements;
    for (const auto& [key, text] : a) {
      if (key.rfind(device.scan_dir + "/in_", 0) != 0 || key.size() < 3 ||
          key.compare(key.size() - 3, 3, "_en") != 0 || text != "1")
        continue;
      const std::string base = key.substr(0, key.size() - 3);
      IioScanElement element;
      element.name = base.substr(device.scan_dir.size() + 4);
      element.index = std::atoi(a[base + "_index"].c_str());
      std::string error;
      auto type = parse_iio_scan_type(a[base + "_type"], &error);
      if (!type) return fail(EINVAL);
      element.type = *type;
      elements.push_back(element);
    }
    if (elements.empty()) return fail(EINVAL);
    auto layout = make_iio_scan_layout(std::move(elements), nullptr);
    if (!layout) return fail(EINVAL);
    device.layout = std::move(*layout);
    device.fifo.clear();
    device.enabled = true;
    device.next_scan_ns = now_ns_ + device.period_ns();
    a[attribute] = "1";
    return 0;
  }
  if (attribute.size() > 3 && attribute.compare(attribute.size() - 3, 3, "_en") == 0) {
    if (value != "0" && value != "1") return fail(EINVAL);
    a[attribute] = value;
    return 0;
  }
  if (attribute == device.buffer_dir + "/length") {
    long length = 0;
    if (!parse_long(value, length) || length < 2) return fail(EINVAL);
    device.length = static_cast<size_t>(length);
    a[attribute] = value;
    return 0;
  }
  if (attribute == "current_timestamp_clock") {
    static const std::set<std::string> clocks{
        "realtime", "monotonic", "monotonic_raw", "realtime_coarse", "monotonic_coarse",
        "boottime", "tai"};
    if (!clocks.count(value)) return fail(EINVAL);
    a[attribute] = value;
    return 0;
  }
  if (attribute == "trigger/current_trigger") {
    bool known = value.empty();
    for (const auto& [entry, name] : triggers_)
      known = known || name == value;
    if (!known) return fail(EINVAL);
    a[attribute] = value;
    return 0;
  }
  if (attribute.find("sampling_frequency") != std::string::npos) {
    char* end = nullptr;
    const double rate = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0' || !device.imu) return fail(EINVAL);
    const auto& rates = device.imu->spec.rates_hz;
    if (std::none_of(rates.begin(), rates.end(),
                     [&](double r) { return std::abs(r - rate) < 1e-6; }))
      return fail(EINVAL);
    a[attribute] = fmt::format("{:g}", rate);
    return 0;
  }
  return fail(EINVAL);
}

bool IioEmulator::ready_locked(const File& file) const {
  return file.attribute.empty() && file.device->enabled && !file.device->fifo.empty();
}

int IioEmulator::poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) {
  std::unique_lock lock(mutex_);
  sync_clock_locked();
  const int64_t wait_ns = timeout_ms < 0 ? 1'000'000'000 : int64_t{timeout_ms} * 1'000'000;
  const int64_t deadline = now_ns_ + wait_ns;
  for (;;) {
    produce_locked();
    int ready = 0;
    for (nfds_t i = 0; i < nfds; ++i) {
      fds[i].revents = 0;
      auto it = files_.find(fds[i].fd);
      if (it == files_.end()) {
        fds[i].revents = POLLNVAL;
      } else if (!it->second.device->plugged) {
        fds[i].revents = POLLERR | POLLHUP;
      } else if (ready_locked(it->second)) {
        fds[i].revents = static_cast<short>(fds[i].events & POLLIN);
      }
      if (fds[i].revents) ++ready;
    }
    if (ready > 0 || now_ns_ >= deadline) return ready;
    const int64_t until = std::min(deadline, next_scan_locked());
    if (!real_clock_) {
      now_ns_ = std::max(now_ns_, until);
      continue;
    }
    lock.unlock();
    std::this_thread::sleep_for(
        std::chrono::nanoseconds(std::max<int64_t>(until - monotonic_now_ns(), 100'000)));
    lock.lock();
    sync_clock_locked();
  }
}

int64_t IioEmulator::monotonic_ns() {
  std::lock_guard lock(mutex_);
  sync_clock_locked();
  return now_ns_;
}

std::vector<std::string> IioEmulator::list_directory(const std::string& path) {
  std::lock_guard lock(mutex_);
  std::set<std::string> names;
  if (path == kRoot) {
    for (const auto& [number, device] : devices_)
      names.insert(device->entry);
    for (const auto& [entry, name] : triggers_)
      names.insert(entry);
    return {names.begin(), names.end()};
  }
  for (const auto& [entry, name] : triggers_) {
    if (path == std::string(kRoot) + "/" + entry) return {"name"};
  }
  std::string rest;
  auto device = device_of_path_locked(path, &rest);
  if (!device || path.rfind(kDev, 0) == 0) return {};
  // Kernels since 5.11 keep the legacy folders beside buffer0/, with buffer0's attributes.
  const bool alias =
      device->buffer_dir == "buffer0" && (rest == "buffer" || rest == "scan_elements");
  const std::string prefix = rest.empty() ? "" : (alias ? std::string("buffer0") : rest) + "/";
  for (const auto& [key, text] : device->attributes) {
    if (key.rfind(prefix, 0) != 0) continue;
    const std::string inside = key.substr(prefix.size());
    names.insert(inside.substr(0, inside.find('/')));
  }
  if (rest.empty() && device->buffer_dir == "buffer0") {
    names.insert("buffer");
    names.insert("scan_elements");
  }
  return {names.begin(), names.end()};
}

}  // namespace ego3dpose::capture
