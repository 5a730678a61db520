#pragma once
// Photographs for the synthetic rooms and outdoor scenes: indoor floors (wood, tiles, carpet,
// concrete), outdoor grounds (asphalt, paving, grass, dirt, sand), walls (brick, plaster,
// wallpaper, panels) and skies (sky and landscape photos), read from freely licensed images that
// Debian packages install (docs/datasets.md "Photographs"; scripts/setup.sh unpacks them under
// data/photos/).
//
// Each entry of a list is an image file, a folder (every image under it, recursively) or a
// folder followed by a glob on the file name (`dir/carpet*.png`; `*` and `?`). Floors, grounds
// and walls become square RGB textures of `texture_size` (the centre square, area-resized) for
// tiling; skies keep their aspect, at most `sky_width` wide.
//
// Thread contract: a PhotoLibrary is immutable after loading; read it from any thread.

#include <random>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::sim {

struct PhotoLibraryConfig {
  // Relative entries: against the config's folder.
  std::vector<std::string> floors, grounds, walls, skies;
  // Share of the environments drawn with photographs (the rest keep the procedural checkers).
  double fraction = 0.0;
  int texture_size = 256;  // a power of two
  int sky_width = 1024;

  void load(ConfigReader& reader);  // the `photos:` section of a synth config
  bool empty() const { return floors.empty() && grounds.empty() && walls.empty() && skies.empty(); }
};

class PhotoLibrary {
 public:
  PhotoLibrary() = default;
  // Reads every image the lists name. Throws ConfigError naming the key when a non-empty list
  // names no readable image; an image that cannot be decoded is a warning naming it, and skipped.
  static PhotoLibrary load(const PhotoLibraryConfig& config, const std::string& config_dir);

  const std::vector<cv::Mat>& floors() const { return floors_; }  // CV_8UC3 RGB, square
  const std::vector<cv::Mat>& grounds() const { return grounds_; }
  const std::vector<cv::Mat>& walls() const { return walls_; }
  const std::vector<cv::Mat>& skies() const { return skies_; }  // CV_8UC3 RGB
  const std::vector<std::string>& floor_paths() const { return floor_paths_; }
  const std::vector<std::string>& ground_paths() const { return ground_paths_; }
  const std::vector<std::string>& wall_paths() const { return wall_paths_; }
  const std::vector<std::string>& sky_paths() const { return sky_paths_; }
  bool empty() const {
    return floors_.empty() && grounds_.empty() && walls_.empty() && skies_.empty();
  }

 private:
  std::vector<cv::Mat> floors_, grounds_, walls_, skies_;
  std::vector<std::string> floor_paths_, ground_paths_, wall_paths_, sky_paths_;
};

// The image files an entry names (see above), sorted; none when it names nothing.
std::vector<std::string> expand_photo_entry(const std::string& entry);

struct Environment;
// Dresses a room in photographs: an indoor floor photo (an outdoor ground photo outdoors; either
// set stands in when the other is empty) and a wall photo, each drawn from the library, turned
// by a multiple of 90° and tinted slightly, made seamless by mirroring (2×2 at half size) and
// laid at a real-world scale (a repeat of 0.8–2 m indoors, 1–3 m outdoors and on walls).
void dress_with_photos(Environment& env, const PhotoLibrary& photos, std::mt19937_64& rng);

}  // namespace ego3dpose::sim
