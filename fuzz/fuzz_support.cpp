#include "fuzz_support.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <system_error>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::fuzz {
namespace fs = std::filesystem;

namespace {

// Removes the scratch folder when the fuzzer exits normally (a crash leaves it for inspection).
struct ScratchDir {
  std::string path;
  ScratchDir() {
    std::string pattern = (fs::temp_directory_path() / "ego3dpose-fuzz-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed: " + pattern);
    path = pattern;
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
};

}  // namespace

const std::string& scratch_dir() {
  static const ScratchDir dir;
  return dir.path;
}

std::string write_scratch(const std::string& relative, std::string_view contents) {
  const fs::path path = fs::path(scratch_dir()) / relative;
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
  return path.string();
}

std::vector<std::string_view> split_parts(const uint8_t* data, size_t size, size_t parts) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> out;
  while (out.size() + 1 < parts) {
    const size_t at = rest.find(kPartSeparator);
    if (at == std::string_view::npos) break;
    out.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kPartSeparator.size());
  }
  out.push_back(rest);
  out.resize(parts);
  return out;
}

std::string join_parts(const std::vector<std::string>& parts) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (i > 0) out += kPartSeparator;
    out += parts[i];
  }
  return out;
}

void exercise_camera(const CameraModel& camera) {
  (void)camera.describe();
  // Validation's promise: a camera that loads has finite, usable parameters. A NaN focal length
  // or centre raises no exception, so it is checked here, where the fuzzer sees it as a crash.
  const Eigen::Vector2d axis = camera.principal_point();
  if (!std::isfinite(axis.x()) || !std::isfinite(axis.y()) || camera.width() < 1 ||
      camera.height() < 1) {
    std::fprintf(stderr, "a camera loaded with unusable parameters: %s\n",
                 camera.describe().c_str());
    std::abort();
  }
  const Projection on_axis = camera.project({0.0, 0.0, 1.0});
  if (!std::isfinite(on_axis.pixel.x()) || !std::isfinite(on_axis.pixel.y())) {
    std::fprintf(stderr,
                 "a camera that loaded projects its optical axis to a non-finite pixel: %s\n",
                 camera.describe().c_str());
    std::abort();
  }
  const Eigen::Vector2d centre(0.5 * (camera.width() - 1), 0.5 * (camera.height() - 1));
  const Eigen::Vector2d pixels[] = {centre, Eigen::Vector2d::Zero(),
                                    Eigen::Vector2d(camera.width() - 1, camera.height() - 1)};
  for (const Eigen::Vector2d& pixel : pixels) {
    const Eigen::Vector3d ray = camera.unproject(pixel);
    (void)camera.project(ray);
  }
  const Eigen::Vector3d points[] = {{0.0, 0.0, 1.0}, {0.3, -0.2, 0.5}, {1.0, 0.0, -0.1}};
  for (const Eigen::Vector3d& p_in_cam : points)
    (void)camera.project(p_in_cam);
}

void quiet_logging() {
  LoggingConfig config;
  config.level = "off";
  log::configure(config);
}

}  // namespace ego3dpose::fuzz
