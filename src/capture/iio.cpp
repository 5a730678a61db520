#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <set>

#include <fcntl.h>
#include <fmt/format.h>

#include <ego3dpose/capture/iio.hpp>
#include <ego3dpose/capture/iio_syscalls.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::capture {
namespace {

std::string trim(std::string text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back())))
    text.pop_back();
  size_t first = 0;
  while (first < text.size() && std::isspace(static_cast<unsigned char>(text[first])))
    ++first;
  return text.substr(first);
}

bool parse_int(const std::string& text, size_t& pos, int& out) {
  const size_t start = pos;
  long value = 0;
  while (pos < text.size() && std::isdigit(static_cast<unsigned char>(text[pos])) &&
         pos - start < 6) {
    value = value * 10 + (text[pos] - '0');
    ++pos;
  }
  if (pos == start) return false;
  out = static_cast<int>(value);
  return true;
}

// A sysfs attribute's text, trimmed; nullopt when it cannot be opened or read.
std::optional<std::string> read_attribute(IioSyscalls& sys, const std::string& path) {
  const int fd = sys.open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  char buffer[4096];
  const ssize_t n = sys.read(fd, buffer, sizeof buffer);
  sys.close(fd);
  if (n < 0) return std::nullopt;
  return trim(std::string(buffer, static_cast<size_t>(n)));
}

IoStatus write_attribute(IioSyscalls& sys, const std::string& path, const std::string& value) {
  const int fd = sys.open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    return {err, fmt::format("'{}': cannot open for writing: {}", path, std::strerror(err))};
  }
  const std::string line = value + "\n";
  const ssize_t n = sys.write(fd, line.data(), line.size());
  const int err = errno;
  sys.close(fd);
  if (n < 0) return {err, fmt::format("'{}': writing '{}': {}", path, value, std::strerror(err))};
  return {};
}

std::optional<double> parse_double(const std::string& text) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0' || !std::isfinite(value)) return std::nullopt;
  return value;
}

bool contains(const std::vector<std::string>& names, const std::string& name) {
  return std::binary_search(names.begin(), names.end(), name);
}

// The device number of "iio:deviceN" (-1 for anything else).
int device_number(const std::string& entry) {
  static const std::string prefix = "iio:device";
  if (entry.rfind(prefix, 0) != 0 || entry.size() == prefix.size()) return -1;
  size_t pos = prefix.size();
  int number = 0;
  if (!parse_int(entry, pos, number) || pos != entry.size()) return -1;
  return number;
}

// True when `name` is longer than `suffix` and ends with it.
bool has_suffix(const std::string& name, const std::string& suffix) {
  return name.size() > suffix.size() &&
         name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Where a device's scan elements and buffer attributes live: bufferY/ holds both since Linux
// 5.11; before, scan_elements/ and buffer/.
struct BufferDirs {
  std::string scan;
  std::string buffer;
};
std::optional<BufferDirs> buffer_dirs(IioSyscalls& sys, const std::string& device_dir) {
  const std::vector<std::string> entries = sys.list_directory(device_dir);
  if (contains(entries, "buffer0")) {
    // 5.11+ keeps scan_elements/ as a copy for old programs; buffer0/ is the one to use.
    const std::string dir = device_dir + "/buffer0";
    const std::vector<std::string> inside = sys.list_directory(dir);
    if (contains(inside, "enable") &&
        std::any_of(inside.begin(), inside.end(),
                    [](const std::string& e) { return has_suffix(e, "_en"); }))
      return BufferDirs{dir, dir};
  }
  if (contains(entries, "scan_elements") && contains(entries, "buffer"))
    return BufferDirs{device_dir + "/scan_elements", device_dir + "/buffer"};
  return std::nullopt;
}

bool has_axes(const std::vector<std::string>& scan_entries, const std::string& kind) {
  for (const char* axis : {"x", "y", "z"}) {
    if (!contains(scan_entries, fmt::format("in_{}_{}_en", kind, axis))) return false;
  }
  return true;
}

struct FoundDevice {
  std::string entry;  // "iio:device0"
  int number = 0;
  std::string name;
  bool accel = false;
  bool gyro = false;
};

std::string strip_suffix(const std::string& name, const std::string& suffix) {
  return has_suffix(name, suffix) ? name.substr(0, name.size() - suffix.size()) : name;
}

// "<chip>-accel" / "<chip>-gyro" (inv_icm42600, st_lsm6dsx "<chip>_accel") → "<chip>".
std::string chip_name(const std::string& name) {
  for (const char* suffix : {"-accel", "_accel", "-gyro", "_gyro"}) {
    const std::string stripped = strip_suffix(name, suffix);
    if (stripped != name) return stripped;
  }
  return name;
}

std::optional<double> sampling_frequency(IioSyscalls& sys, const std::string& device_dir,
                                         const std::string& kind) {
  for (const std::string& attribute :
       {"in_" + kind + "_sampling_frequency", std::string("sampling_frequency")}) {
    if (auto text = read_attribute(sys, device_dir + "/" + attribute)) {
      if (auto value = parse_double(*text)) return value;
    }
  }
  return std::nullopt;
}

}  // namespace

std::optional<IioScanType> parse_iio_scan_type(const std::string& raw, std::string* error) {
  const std::string text = trim(raw);
  auto fail = [&](const std::string& why) -> std::optional<IioScanType> {
    if (error) *error = fmt::format("scan type '{}': {}", text, why);
    return std::nullopt;
  };
  IioScanType type;
  if (text.rfind("le:", 0) == 0) {
    type.big_endian = false;
  } else if (text.rfind("be:", 0) == 0) {
    type.big_endian = true;
  } else {
    return fail("must start with le: or be:");
  }
  size_t pos = 3;
  if (pos >= text.size() || (text[pos] != 's' && text[pos] != 'u'))
    return fail("expected s or u after the endianness");
  type.is_signed = text[pos] == 's';
  ++pos;
  if (!parse_int(text, pos, type.bits)) return fail("expected the number of bits");
  if (pos >= text.size() || text[pos] != '/') return fail("expected '/' after the bits");
  ++pos;
  if (!parse_int(text, pos, type.storage_bits)) return fail("expected the storage bits");
  if (pos < text.size() && text[pos] == 'X') {
    ++pos;
    if (!parse_int(text, pos, type.repeat) || type.repeat < 1)
      return fail("expected a repeat count");
  }
  if (pos < text.size()) {
    if (text.compare(pos, 2, ">>") != 0) return fail("expected '>>shift'");
    pos += 2;
    if (!parse_int(text, pos, type.shift)) return fail("expected the shift");
  }
  if (pos != text.size()) return fail("unexpected text after the shift");
  if (type.storage_bits != 8 && type.storage_bits != 16 && type.storage_bits != 32 &&
      type.storage_bits != 64)
    return fail("storage bits must be 8, 16, 32 or 64");
  if (type.bits < 1 || type.bits + type.shift > type.storage_bits)
    return fail("bits and shift do not fit the storage");
  if (type.repeat > 16) return fail("repeat count above 16");
  return type;
}

int64_t decode_iio_element(const IioScanType& type, const uint8_t* bytes) {
  const int n = type.storage_bits / 8;
  uint64_t value = 0;
  for (int i = 0; i < n; ++i) {
    const uint64_t byte = bytes[type.big_endian ? i : n - 1 - i];
    value = (value << 8) | byte;
  }
  value >>= type.shift;
  if (type.bits < 64) {
    const uint64_t mask = (uint64_t{1} << type.bits) - 1;
    value &= mask;
    if (type.is_signed && (value >> (type.bits - 1)) != 0) value |= ~mask;  // sign-extend
  }
  return static_cast<int64_t>(value);
}

const IioScanElement* IioScanLayout::find(const std::string& name) const {
  for (const IioScanElement& element : elements) {
    if (element.name == name) return &element;
  }
  return nullptr;
}

std::optional<IioScanLayout> make_iio_scan_layout(std::vector<IioScanElement> elements,
                                                  std::string* error) {
  std::sort(elements.begin(), elements.end(),
            [](const IioScanElement& a, const IioScanElement& b) { return a.index < b.index; });
  IioScanLayout layout;
  size_t bytes = 0;
  size_t largest = 1;
  for (size_t i = 0; i < elements.size(); ++i) {
    IioScanElement& element = elements[i];
    if (i > 0 && elements[i - 1].index == element.index) {
      if (error)
        *error = fmt::format("scan elements '{}' and '{}' share index {}", elements[i - 1].name,
                             element.name, element.index);
      return std::nullopt;
    }
    const size_t length = static_cast<size_t>(element.type.storage_bytes());
    // Aligned to the element's size, as the kernel does (sizes here are powers of two: a
    // repeated element aligns to one of its values).
    const size_t align = static_cast<size_t>(element.type.storage_bits / 8);
    bytes = (bytes + align - 1) / align * align;
    element.offset = bytes;
    bytes += length;
    largest = std::max(largest, align);
  }
  layout.scan_bytes = (bytes + largest - 1) / largest * largest;
  layout.elements = std::move(elements);
  return layout;
}

size_t decode_iio_scans(const IioScanLayout& layout, const IioChannelScales& scales,
                        const uint8_t* bytes, size_t size, std::vector<IioScan>& out) {
  if (layout.scan_bytes == 0) return 0;
  static const char* const kAxes[3] = {"x", "y", "z"};
  const IioScanElement* timestamp = layout.find("timestamp");
  const IioScanElement* accel[3];
  const IioScanElement* gyro[3];
  bool has_accel = true;
  bool has_gyro = true;
  for (int a = 0; a < 3; ++a) {
    accel[a] = layout.find(fmt::format("accel_{}", kAxes[a]));
    gyro[a] = layout.find(fmt::format("anglvel_{}", kAxes[a]));
    has_accel = has_accel && accel[a] != nullptr;
    has_gyro = has_gyro && gyro[a] != nullptr;
  }
  size_t used = 0;
  while (size - used >= layout.scan_bytes) {
    const uint8_t* scan = bytes + used;
    IioScan s;
    if (timestamp) s.t_ns = decode_iio_element(timestamp->type, scan + timestamp->offset);
    s.has_accel = has_accel;
    s.has_gyro = has_gyro;
    for (int a = 0; a < 3; ++a) {
      if (has_accel) {
        const double raw =
            static_cast<double>(decode_iio_element(accel[a]->type, scan + accel[a]->offset));
        s.accel_m_s2[a] = (raw + scales.accel_offset[a]) * scales.accel_scale[a];
      }
      if (has_gyro) {
        const double raw =
            static_cast<double>(decode_iio_element(gyro[a]->type, scan + gyro[a]->offset));
        s.gyro_rad_s[a] = (raw + scales.gyro_offset[a]) * scales.gyro_scale[a];
      }
    }
    out.push_back(s);
    used += layout.scan_bytes;
  }
  return used;
}

std::string IioImuInfo::describe() const {
  std::string where;
  for (size_t i = 0; i < devices.size(); ++i)
    where += (i ? " + " : "") + devices[i];
  return fmt::format(
      "{}: {} (accel + anglvel{}{})", name, where, devices.size() > 1 ? ", two devices" : "",
      sampling_frequency_hz > 0 ? fmt::format(", {:g} Hz", sampling_frequency_hz) : std::string());
}

std::vector<IioImuInfo> find_iio_imus(IioSyscalls& sys, const std::string& devices_dir) {
  std::vector<FoundDevice> found;
  for (const std::string& entry : sys.list_directory(devices_dir)) {
    const int number = device_number(entry);
    if (number < 0) continue;
    const std::string dir = devices_dir + "/" + entry;
    const auto dirs = buffer_dirs(sys, dir);
    if (!dirs) continue;  // no buffer: not one we can stream
    const std::vector<std::string> scan = sys.list_directory(dirs->scan);
    FoundDevice device{entry, number, read_attribute(sys, dir + "/name").value_or(entry),
                       has_axes(scan, "accel"), has_axes(scan, "anglvel")};
    if (device.accel || device.gyro) found.push_back(device);
  }
  std::sort(found.begin(), found.end(),
            [](const FoundDevice& a, const FoundDevice& b) { return a.number < b.number; });
  std::vector<IioImuInfo> imus;
  std::set<std::string> paired;
  for (const FoundDevice& device : found) {
    if (paired.count(device.entry)) continue;
    const std::string dir = devices_dir + "/" + device.entry;
    if (device.accel && device.gyro) {
      imus.push_back(
          {device.name, {device.entry}, sampling_frequency(sys, dir, "accel").value_or(0.0)});
      continue;
    }
    if (!device.accel) continue;  // a gyro is taken with its accelerometer
    // The gyroscope of the same chip: the nearest device number with the same chip name.
    const FoundDevice* partner = nullptr;
    for (const FoundDevice& other : found) {
      if (!other.gyro || other.accel || paired.count(other.entry) ||
          chip_name(other.name) != chip_name(device.name))
        continue;
      if (!partner ||
          std::abs(other.number - device.number) < std::abs(partner->number - device.number))
        partner = &other;
    }
    if (!partner) continue;  // a lone accelerometer cannot carry the attitude
    paired.insert(partner->entry);
    imus.push_back({chip_name(device.name),
                    {device.entry, partner->entry},
                    sampling_frequency(sys, dir, "accel").value_or(0.0)});
  }
  return imus;
}

std::string format_iio_imus(const std::vector<IioImuInfo>& imus, const std::string& devices_dir) {
  if (imus.empty())
    return fmt::format("IIO IMUs: none under {} (with accelerometer and gyroscope buffers)\n",
                       devices_dir);
  std::string out = fmt::format("IIO IMUs ({}):\n", imus.size());
  for (const IioImuInfo& imu : imus)
    out += fmt::format("  {}\n    wearer.imu: {}   (or {})\n", imu.describe(), imu.name,
                       imu.devices.front());
  return out;
}

IioImu::IioImu(IioSyscalls& sys, IioImuOptions options) : sys_(sys), options_(std::move(options)) {}

IioImu::~IioImu() {
  stop();
}

void IioImu::stop() {
  for (Stream& stream : streams_) {
    if (stream.fd >= 0) sys_.close(stream.fd);
    // Best effort: an unplugged device has no attributes left to write.
    if (stream.enabled_by_us) (void)write_attribute(sys_, stream.buffer_dir + "/enable", "0");
  }
  streams_.clear();
  accel_history_.clear();
  gyro_waiting_.clear();
}

IoStatus IioImu::start() {
  stop();
  const std::vector<IioImuInfo> imus = find_iio_imus(sys_, options_.devices_dir);
  const IioImuInfo* chosen = nullptr;
  for (const IioImuInfo& imu : imus) {
    const bool by_device =
        std::find(imu.devices.begin(), imu.devices.end(), options_.device) != imu.devices.end();
    if (options_.device.empty() || by_device || imu.name == options_.device) {
      chosen = &imu;
      break;
    }
  }
  if (!chosen) {
    std::string seen;
    for (const IioImuInfo& imu : imus)
      seen += (seen.empty() ? "" : "; ") + imu.describe();
    return {ENODEV,
            fmt::format(
                "no IIO IMU{} under '{}' ({})",
                options_.device.empty() ? "" : " '" + options_.device + "'", options_.devices_dir,
                seen.empty() ? "none with accelerometer and gyroscope buffers" : "found: " + seen)};
  }
  info_ = *chosen;
  const bool one_device = info_.devices.size() == 1;
  for (size_t i = 0; i < info_.devices.size(); ++i) {
    Stream stream;
    const bool accel = one_device || i == 0;
    const bool gyro = one_device || i == 1;
    if (IoStatus status = open_stream(info_.devices[i], accel, gyro, stream); !status.ok()) {
      streams_.push_back(std::move(stream));  // so stop() undoes what was done
      stop();
      return status;
    }
    streams_.push_back(std::move(stream));
  }
  if (auto rate = sampling_frequency(sys_, options_.devices_dir + "/" + info_.devices[0], "accel"))
    info_.sampling_frequency_hz = *rate;
  return {};
}

IoStatus IioImu::open_stream(const std::string& device, bool want_accel, bool want_gyro,
                             Stream& out) {
  const std::string dir = options_.devices_dir + "/" + device;
  out.device = device;
  const auto dirs = buffer_dirs(sys_, dir);
  if (!dirs) return {ENODEV, fmt::format("'{}': has no IIO buffer", dir)};
  out.buffer_dir = dirs->buffer;
  const std::vector<std::string> attributes = sys_.list_directory(dir);

  // A buffer left enabled (by another program, or by us before a crash) cannot be reconfigured.
  if (read_attribute(sys_, out.buffer_dir + "/enable").value_or("0") != "0") {
    if (IoStatus s = write_attribute(sys_, out.buffer_dir + "/enable", "0"); !s.ok()) return s;
  }
  // The kernel stamps scans with CLOCK_REALTIME unless told otherwise; the cameras use
  // CLOCK_MONOTONIC, and the two must share one clock.
  if (!contains(attributes, "current_timestamp_clock"))
    return {EINVAL, fmt::format("'{}': has no current_timestamp_clock (Linux before 4.10): its "
                                "timestamps cannot be put on the cameras' clock",
                                dir)};
  if (IoStatus s = write_attribute(sys_, dir + "/current_timestamp_clock", "monotonic"); !s.ok())
    return s;

  // The output data rate: asked for, and whatever the driver chose is used.
  for (const std::string& kind : {std::string("accel"), std::string("anglvel")}) {
    if ((kind == "accel" && !want_accel) || (kind == "anglvel" && !want_gyro)) continue;
    for (const std::string& attribute :
         {"in_" + kind + "_sampling_frequency", std::string("sampling_frequency")}) {
      if (!contains(attributes, attribute)) continue;
      if (IoStatus s =
              write_attribute(sys_, dir + "/" + attribute, fmt::format("{:g}", options_.rate_hz));
          !s.ok()) {
        log::get("capture")->warn("{}: keeping the driver's rate ({})", device, s.message);
      }
      break;
    }
  }

  // Scales and offsets: per axis where the driver has them, else per kind (the usual case).
  static const char* const kAxes[3] = {"x", "y", "z"};
  auto load_scales = [&](const std::string& kind, double* scale, double* offset) -> IoStatus {
    for (int a = 0; a < 3; ++a) {
      const std::string per_axis = fmt::format("in_{}_{}_scale", kind, kAxes[a]);
      const std::string shared = fmt::format("in_{}_scale", kind);
      const std::string& file = contains(attributes, per_axis) ? per_axis : shared;
      const auto text = read_attribute(sys_, dir + "/" + file);
      if (!text) return {EINVAL, fmt::format("'{}/{}': missing or unreadable", dir, file)};
      const auto value = parse_double(*text);
      if (!value || *value <= 0.0)
        return {EINVAL, fmt::format("'{}/{}': '{}' is not a positive scale", dir, file, *text)};
      scale[a] = *value;
      for (const std::string& name :
           {fmt::format("in_{}_{}_offset", kind, kAxes[a]), fmt::format("in_{}_offset", kind)}) {
        if (!contains(attributes, name)) continue;
        const auto off = parse_double(read_attribute(sys_, dir + "/" + name).value_or(""));
        if (!off) return {EINVAL, fmt::format("'{}/{}': not a number", dir, name)};
        offset[a] = *off;
        break;
      }
    }
    return {};
  };
  if (want_accel) {
    if (IoStatus s = load_scales("accel", out.scales.accel_scale, out.scales.accel_offset); !s.ok())
      return s;
  }
  if (want_gyro) {
    if (IoStatus s = load_scales("anglvel", out.scales.gyro_scale, out.scales.gyro_offset); !s.ok())
      return s;
  }

  // Scan elements: ours on, the rest off (a temperature channel another program left on would
  // only cost bandwidth, so a refusal there is not an error: the layout reads back what is on).
  std::set<std::string> wanted{"timestamp"};
  for (const char* axis : kAxes) {
    if (want_accel) wanted.insert(fmt::format("accel_{}", axis));
    if (want_gyro) wanted.insert(fmt::format("anglvel_{}", axis));
  }
  std::vector<IioScanElement> elements;
  for (const std::string& entry : sys_.list_directory(dirs->scan)) {
    if (entry.size() < 7 || entry.rfind("in_", 0) != 0 || !has_suffix(entry, "_en")) continue;
    const std::string name = entry.substr(3, entry.size() - 6);
    const std::string base = dirs->scan + "/in_" + name;
    const bool want = wanted.count(name) > 0;
    IoStatus s = write_attribute(sys_, base + "_en", want ? "1" : "0");
    if (!s.ok() && want) return s;
    if (read_attribute(sys_, base + "_en").value_or("0") == "0") {
      if (want) return {EINVAL, fmt::format("'{}_en': the driver did not enable it", base)};
      continue;
    }
    IioScanElement element;
    element.name = name;
    const auto index = read_attribute(sys_, base + "_index");
    size_t pos = 0;
    if (!index || !parse_int(*index, pos, element.index) || pos != index->size())
      return {EINVAL, fmt::format("'{}_index': missing or not a number", base)};
    const auto type_text = read_attribute(sys_, base + "_type");
    if (!type_text) return {EINVAL, fmt::format("'{}_type': missing or unreadable", base)};
    std::string error;
    const auto type = parse_iio_scan_type(*type_text, &error);
    if (!type) return {EINVAL, fmt::format("'{}_type': {}", base, error)};
    if (want && type->repeat != 1)
      return {EINVAL, fmt::format("'{}_type': repeated values are not an IMU axis", base)};
    if (name == "timestamp" && type->storage_bits != 64)
      return {EINVAL, fmt::format("'{}_type': a timestamp is 64 bits, got '{}'", base, *type_text)};
    element.type = *type;
    elements.push_back(element);
  }
  for (const std::string& name : wanted) {
    if (std::none_of(elements.begin(), elements.end(),
                     [&](const IioScanElement& e) { return e.name == name; }))
      return {EINVAL, fmt::format("'{}': has no scan element in_{}", dirs->scan, name)};
  }
  std::string error;
  auto layout = make_iio_scan_layout(std::move(elements), &error);
  if (!layout) return {EINVAL, fmt::format("'{}': {}", dirs->scan, error)};
  out.layout = std::move(*layout);

  // Drivers that fill the buffer from a data-ready trigger (mpu6050, bmi160) register one named
  // "<name>-dev<N>"; most set it themselves, and one left empty is set here.
  if (contains(attributes, "trigger")) {
    const std::string current = dir + "/trigger/current_trigger";
    if (read_attribute(sys_, current).value_or("").empty()) {
      const std::string name = read_attribute(sys_, dir + "/name").value_or(device);
      const std::string wanted_trigger = fmt::format("{}-dev{}", name, device_number(device));
      bool set = false;
      for (const std::string& entry : sys_.list_directory(options_.devices_dir)) {
        if (entry.rfind("trigger", 0) != 0) continue;
        if (read_attribute(sys_, options_.devices_dir + "/" + entry + "/name").value_or("") !=
            wanted_trigger)
          continue;
        if (IoStatus s = write_attribute(sys_, current, wanted_trigger); !s.ok()) return s;
        set = true;
        break;
      }
      if (!set)
        return {ENODEV, fmt::format("'{}': no trigger is set and there is no '{}' to set "
                                    "(does the driver have its interrupt line?)",
                                    current, wanted_trigger)};
    }
  }

  (void)write_attribute(sys_, out.buffer_dir + "/length", std::to_string(options_.buffer_scans));
  const std::string node = options_.dev_dir + "/" + device;
  out.fd = sys_.open(node.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (out.fd < 0) {
    const int err = errno;
    return {err, fmt::format("'{}': cannot open: {}", node, std::strerror(err))};
  }
  if (IoStatus s = write_attribute(sys_, out.buffer_dir + "/enable", "1"); !s.ok()) return s;
  out.enabled_by_us = true;
  return {};
}

bool IioImu::plausible(const ImuSample& sample) const {
  return sample.accel_m_s2.allFinite() && sample.gyro_rad_s.allFinite() &&
         sample.accel_m_s2.norm() <= options_.max_accel_m_s2 &&
         sample.gyro_rad_s.norm() <= options_.max_gyro_rad_s && sample.t_ns > last_t_ns_;
}

void IioImu::emit(std::vector<IioScan>& accel, std::vector<IioScan>& gyro,
                  std::vector<ImuSample>& out) {
  auto push = [&](const ImuSample& sample) {
    if (!plausible(sample)) {
      ++stats_.rejected;
      return;
    }
    last_t_ns_ = sample.t_ns;
    ++stats_.samples;
    out.push_back(sample);
  };
  if (streams_.size() == 1) {
    for (const IioScan& scan : accel)
      push({scan.t_ns, scan.gyro_rad_s, scan.accel_m_s2});
    return;
  }
  // Two devices: each gyro scan takes the accelerometer interpolated at its time, once the
  // accelerometer has a scan at or after it.
  for (const IioScan& scan : accel) {
    if (accel_history_.empty() || scan.t_ns > accel_history_.back().t_ns)
      accel_history_.push_back(scan);
  }
  for (const IioScan& scan : gyro)
    gyro_waiting_.push_back(scan);
  while (!gyro_waiting_.empty() && !accel_history_.empty()) {
    const IioScan& g = gyro_waiting_.front();
    if (g.t_ns > accel_history_.back().t_ns) break;  // wait for the accelerometer
    if (g.t_ns >= accel_history_.front().t_ns) {
      // The first accelerometer scan at or after the gyro's, and the one before it (if any).
      size_t k = 0;
      while (accel_history_[k].t_ns < g.t_ns)
        ++k;
      const IioScan& a1 = accel_history_[k];
      const IioScan& a0 = accel_history_[k > 0 ? k - 1 : 0];
      const double span = static_cast<double>(a1.t_ns - a0.t_ns);
      const double w = span > 0 ? static_cast<double>(g.t_ns - a0.t_ns) / span : 1.0;
      push({g.t_ns, g.gyro_rad_s, (1.0 - w) * a0.accel_m_s2 + w * a1.accel_m_s2});
    } else {
      ++stats_.rejected;  // before the accelerometer's first scan
    }
    gyro_waiting_.pop_front();
  }
  // Keep the accelerometer scans the waiting gyro scans need; an accelerometer that has stopped
  // leaves gyro scans waiting, and only the latest few are kept (no sample: camera-only).
  if (!accel_history_.empty()) {
    const int64_t needed_from =
        gyro_waiting_.empty() ? accel_history_.back().t_ns : gyro_waiting_.front().t_ns;
    while (accel_history_.size() > 2 && accel_history_[1].t_ns <= needed_from)
      accel_history_.pop_front();
  }
  while (gyro_waiting_.size() > 64) {
    gyro_waiting_.pop_front();
    ++stats_.rejected;
  }
}

IoStatus IioImu::read(int timeout_ms, std::vector<ImuSample>& out) {
  if (streams_.empty()) return {ENODEV, "the IIO IMU is not started"};
  std::vector<pollfd> fds;
  for (const Stream& stream : streams_)
    fds.push_back({stream.fd, POLLIN, 0});
  const int ready = sys_.poll(fds.data(), fds.size(), timeout_ms);
  if (ready < 0) {
    const int err = errno;
    if (err == EINTR) return {};
    return {err, fmt::format("'{}' poll: {}", streams_[0].device, std::strerror(err))};
  }
  std::vector<IioScan> accel, gyro;
  for (size_t i = 0; i < streams_.size(); ++i) {
    Stream& stream = streams_[i];
    const std::string node = options_.dev_dir + "/" + stream.device;
    if (fds[i].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      stop();
      return {ENODEV, fmt::format("'{}': the device is gone", node)};
    }
    if (!(fds[i].revents & POLLIN)) continue;
    uint8_t buffer[4096];
    const ssize_t n = sys_.read(stream.fd, buffer, sizeof buffer);
    if (n < 0) {
      const int err = errno;
      if (err == EAGAIN || err == EINTR) continue;
      stop();
      return {err, fmt::format("'{}' read: {}", node, std::strerror(err))};
    }
    stream.pending.insert(stream.pending.end(), buffer, buffer + n);
    std::vector<IioScan>& into = (streams_.size() == 1 || i == 0) ? accel : gyro;
    const size_t used = decode_iio_scans(stream.layout, stream.scales, stream.pending.data(),
                                         stream.pending.size(), into);
    stream.pending.erase(stream.pending.begin(), stream.pending.begin() + static_cast<long>(used));
  }
  emit(accel, gyro, out);
  return {};
}

}  // namespace ego3dpose::capture
