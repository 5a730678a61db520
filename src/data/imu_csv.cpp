#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

constexpr const char* kHeader =
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

}  // namespace

std::vector<ImuSample> parse_imu_csv(std::string_view text, const std::string& source) {
  std::vector<ImuSample> samples;
  size_t line_number = 0;
  while (!text.empty()) {
    const size_t end = text.find('\n');
    const std::string_view raw = text.substr(0, end);
    text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
    ++line_number;
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    const auto fail = [&](const std::string& why) {
      return DatasetError(fmt::format("{}:{}: {}", source, line_number, why));
    };
    std::string fields[7];
    size_t count = 0;
    for (std::string_view rest = line;; ++count) {
      const size_t comma = rest.find(',');
      if (count < 7) fields[count] = std::string(trim(rest.substr(0, comma)));
      if (comma == std::string_view::npos) {
        ++count;
        break;
      }
      rest.remove_prefix(comma + 1);
    }
    if (count != 7) {
      throw fail(
          fmt::format("expected 7 columns (timestamp [ns], 3 gyroscope rad/s, 3 "
                      "accelerometer m/s^2), found {}",
                      count));
    }
    ImuSample s;
    {
      errno = 0;
      char* used = nullptr;
      const long long t = std::strtoll(fields[0].c_str(), &used, 10);
      if (fields[0].empty() || *used != '\0' || errno == ERANGE)
        throw fail("bad timestamp '" + fields[0].substr(0, 40) + "'");
      s.t_ns = t;
    }
    double values[6];
    for (int i = 0; i < 6; ++i) {
      const std::string& f = fields[i + 1];
      char* used = nullptr;
      values[i] = std::strtod(f.c_str(), &used);
      if (f.empty() || *used != '\0') throw fail("bad number '" + f.substr(0, 40) + "'");
      if (!std::isfinite(values[i])) throw fail("value '" + f.substr(0, 40) + "' is not finite");
    }
    s.gyro_rad_s = {values[0], values[1], values[2]};
    s.accel_m_s2 = {values[3], values[4], values[5]};
    if (!samples.empty() && s.t_ns <= samples.back().t_ns) {
      throw fail(fmt::format("timestamp {} is not after the previous row's {}", s.t_ns,
                             samples.back().t_ns));
    }
    samples.push_back(s);
  }
  return samples;
}

std::vector<ImuSample> read_imu_csv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path + ": cannot open");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_imu_csv(text.str(), path);
}

std::string format_imu_csv(const std::vector<ImuSample>& samples) {
  std::string out = kHeader;
  for (size_t i = 0; i < samples.size(); ++i) {
    const ImuSample& s = samples[i];
    if (i > 0 && s.t_ns <= samples[i - 1].t_ns)
      throw std::invalid_argument("format_imu_csv: timestamps must increase");
    // {} prints the shortest text that reads back to the same double.
    out += fmt::format("{},{},{},{},{},{},{}\n", s.t_ns, s.gyro_rad_s.x(), s.gyro_rad_s.y(),
                       s.gyro_rad_s.z(), s.accel_m_s2.x(), s.accel_m_s2.y(), s.accel_m_s2.z());
  }
  return out;
}

void write_imu_csv(const std::string& path, const std::vector<ImuSample>& samples) {
  write_file_atomically(path, format_imu_csv(samples));
}

}  // namespace ego3dpose::data
