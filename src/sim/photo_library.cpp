#include <algorithm>
#include <cctype>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/sim/name_pattern.hpp>
#include <ego3dpose/sim/photo_library.hpp>
#include <ego3dpose/sim/renderer.hpp>

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

bool is_image_file(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".webp";
}

// The centre square, area-resized to `size`, RGB.
cv::Mat square_texture(const cv::Mat& bgr, int size) {
  const int side = std::min(bgr.cols, bgr.rows);
  const cv::Mat centre = bgr(cv::Rect((bgr.cols - side) / 2, (bgr.rows - side) / 2, side, side));
  cv::Mat resized, rgb;
  cv::resize(centre, resized, cv::Size(size, size), 0, 0,
             side > size ? cv::INTER_AREA : cv::INTER_LINEAR);
  cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat sky_image(const cv::Mat& bgr, int max_width) {
  cv::Mat out = bgr;
  if (bgr.cols > max_width) {
    const int height = std::max(1, bgr.rows * max_width / bgr.cols);
    cv::resize(bgr, out, cv::Size(max_width, height), 0, 0, cv::INTER_AREA);
  }
  cv::Mat rgb;
  cv::cvtColor(out, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

void load_list(const std::vector<std::string>& entries, const std::string& config_dir,
               const std::string& key, bool square, const PhotoLibraryConfig& config,
               std::vector<cv::Mat>& images, std::vector<std::string>& paths) {
  auto logger = log::get("sim");
  for (const std::string& entry : entries) {
    const fs::path p(entry);
    const std::string resolved = p.is_absolute() ? entry : (fs::path(config_dir) / p).string();
    for (const std::string& file : expand_photo_entry(resolved)) {
      // IMREAD_COLOR drops alpha (a few rugs have it) and turns grey images to three channels.
      const cv::Mat bgr = cv::imread(file, cv::IMREAD_COLOR);
      if (bgr.empty() || bgr.cols < 16 || bgr.rows < 16) {
        logger->warn("photos.{}: '{}' is not a readable image; skipped", key, file);
        continue;
      }
      images.push_back(square ? square_texture(bgr, config.texture_size)
                              : sky_image(bgr, config.sky_width));
      paths.push_back(file);
    }
  }
  if (!entries.empty() && images.empty()) {
    throw ConfigError("photos." + key +
                      ": no readable image in the files and folders it names (did "
                      "scripts/setup.sh unpack the photographs? docs/datasets.md \"Photographs\")");
  }
}

// A seamless tile: the photo at half size beside its mirror images (2×2), turned and tinted.
cv::Mat seamless_tile(const cv::Mat& rgb, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  cv::Mat half;
  cv::resize(rgb, half, cv::Size(rgb.cols / 2, rgb.rows / 2), 0, 0, cv::INTER_AREA);
  const int turns = static_cast<int>(rng() % 4);
  for (int t = 0; t < turns; ++t)
    cv::rotate(half, half, cv::ROTATE_90_CLOCKWISE);
  cv::Mat right, bottom, both, top_row, bottom_row, tile;
  cv::flip(half, right, 1);
  cv::flip(half, bottom, 0);
  cv::flip(half, both, -1);
  cv::hconcat(half, right, top_row);
  cv::hconcat(bottom, both, bottom_row);
  cv::vconcat(top_row, bottom_row, tile);
  const cv::Scalar tint(0.9 + 0.2 * u(rng), 0.9 + 0.2 * u(rng), 0.9 + 0.2 * u(rng));
  cv::multiply(tile, tint, tile);
  return tile;
}

}  // namespace

void dress_with_photos(Environment& env, const PhotoLibrary& photos, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<cv::Mat>& preferred = env.indoor ? photos.floors() : photos.grounds();
  const std::vector<cv::Mat>& floors =
      preferred.empty() ? (env.indoor ? photos.grounds() : photos.floors()) : preferred;
  if (!floors.empty()) {
    env.floor_texture = seamless_tile(floors[rng() % floors.size()], rng);
    env.floor_tile_m = env.indoor ? 0.8 + 1.2 * u(rng) : 1.0 + 2.0 * u(rng);
  }
  if (!photos.walls().empty()) {
    env.wall_texture = seamless_tile(photos.walls()[rng() % photos.walls().size()], rng);
    env.wall_tile_m = 1.0 + 2.0 * u(rng);
  }
}

void PhotoLibraryConfig::load(ConfigReader& reader) {
  reader.get("floors", floors);
  reader.get("grounds", grounds);
  reader.get("walls", walls);
  reader.get("skies", skies);
  reader.get("fraction", fraction);
  reader.check(fraction >= 0 && fraction <= 1, "fraction", "must be in [0, 1]");
  reader.get("texture_size", texture_size);
  reader.check(
      texture_size >= 16 && texture_size <= 4096 && (texture_size & (texture_size - 1)) == 0,
      "texture_size", "must be a power of two from 16 to 4096");
  reader.get("sky_width", sky_width);
  reader.check(sky_width >= 64 && sky_width <= 8192, "sky_width", "must be 64..8192 pixels");
  reader.check(fraction == 0 || !empty(), "fraction",
               "is above 0, but floors, grounds, walls and skies name no photographs");
}

std::vector<std::string> expand_photo_entry(const std::string& entry) {
  std::vector<std::string> files;
  const fs::path p(entry);
  std::error_code ec;
  if (fs::is_regular_file(p, ec)) {
    files.push_back(p.string());
  } else if (fs::is_directory(p, ec)) {
    for (auto it = fs::recursive_directory_iterator(p, ec); !ec && it != fs::end(it);
         it.increment(ec)) {
      if (it->is_regular_file(ec) && is_image_file(it->path()))
        files.push_back(it->path().string());
    }
  } else if (p.filename().string().find_first_of("*?") != std::string::npos &&
             fs::is_directory(p.parent_path(), ec)) {
    const std::vector<std::string> pattern{p.filename().string()};
    for (const auto& f : fs::directory_iterator(p.parent_path(), ec)) {
      if (f.is_regular_file(ec) && is_image_file(f.path()) &&
          matches_any_pattern(f.path().filename().string(), pattern))
        files.push_back(f.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

PhotoLibrary PhotoLibrary::load(const PhotoLibraryConfig& config, const std::string& config_dir) {
  PhotoLibrary library;
  load_list(config.floors, config_dir, "floors", true, config, library.floors_,
            library.floor_paths_);
  load_list(config.grounds, config_dir, "grounds", true, config, library.grounds_,
            library.ground_paths_);
  load_list(config.walls, config_dir, "walls", true, config, library.walls_, library.wall_paths_);
  load_list(config.skies, config_dir, "skies", false, config, library.skies_, library.sky_paths_);
  log::get("sim")->info("photographs: {} floors, {} grounds, {} walls, {} skies",
                        library.floors_.size(), library.grounds_.size(), library.walls_.size(),
                        library.skies_.size());
  return library;
}

}  // namespace ego3dpose::sim
