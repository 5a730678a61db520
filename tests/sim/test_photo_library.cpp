// The photo library: entries name files, folders or globs; floors become square RGB textures of
// the configured size; an unreadable image is skipped, and a list that names nothing readable is
// an error naming its key. One test reads the photographs setup.sh unpacks, when they are there.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/sim/photo_library.hpp>

#include "support/temp_dir.hpp"

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

void write_image(const fs::path& path, int width, int height, const cv::Scalar& bgr) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(height, width, CV_8UC3, bgr)));
}

TEST(PhotoLibrary, EntriesAreFilesFoldersOrGlobs) {
  test::TempDir dir;
  const fs::path root = dir.path();
  write_image(root / "floors" / "carpet01.png", 64, 32, {10, 20, 30});
  write_image(root / "floors" / "carpet02.jpg", 40, 40, {10, 20, 30});
  write_image(root / "floors" / "wood01.png", 40, 40, {10, 20, 30});
  write_image(root / "walls" / "deep" / "brick.png", 50, 50, {0, 0, 200});
  std::ofstream(root / "walls" / "notes.txt") << "not an image\n";
  EXPECT_EQ(expand_photo_entry((root / "floors" / "carpet*").string()).size(), 2u);
  EXPECT_EQ(expand_photo_entry((root / "floors" / "wood01.png").string()).size(), 1u);
  EXPECT_EQ(expand_photo_entry((root / "walls").string()).size(), 1u);  // recursive, images only
  EXPECT_TRUE(expand_photo_entry((root / "nowhere" / "*.png").string()).empty());

  PhotoLibraryConfig config;
  config.floors = {"floors/carpet*"};  // relative to the config's folder
  config.walls = {(root / "walls").string()};
  config.texture_size = 32;
  const PhotoLibrary library = PhotoLibrary::load(config, root.string());
  ASSERT_EQ(library.floors().size(), 2u);
  EXPECT_EQ(library.floors()[0].size(), cv::Size(32, 32));  // the centre square of 64×32
  const cv::Vec3b rgb = library.floors()[0].at<cv::Vec3b>(5, 5);
  EXPECT_EQ(rgb, cv::Vec3b(30, 20, 10)) << "textures are RGB";
  ASSERT_EQ(library.walls().size(), 1u);
  EXPECT_EQ(library.wall_paths()[0], (root / "walls" / "deep" / "brick.png").string());
  EXPECT_TRUE(library.skies().empty());
}

TEST(PhotoLibrary, UnreadableImagesAreSkippedAndEmptyListsNameTheirKey) {
  test::TempDir dir;
  write_image(dir.path() / "skies" / "good.png", 80, 40, {200, 150, 100});
  std::ofstream(dir.path() / "skies" / "broken.png") << "PNG? no";
  PhotoLibraryConfig config;
  config.skies = {"skies"};
  config.sky_width = 64;
  const PhotoLibrary library = PhotoLibrary::load(config, dir.path().string());
  ASSERT_EQ(library.skies().size(), 1u);
  EXPECT_EQ(library.skies()[0].size(), cv::Size(64, 32));  // aspect kept

  config.skies = {"skies/broken.png"};
  try {
    PhotoLibrary::load(config, dir.path().string());
    FAIL() << "loaded a list without a readable image";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("photos.skies"), std::string::npos) << e.what();
  }
  ConfigReader reader = ConfigReader::from_string("texture_size: 100\n", "synth.yaml");
  PhotoLibraryConfig bad;
  try {
    bad.load(reader);
    FAIL() << "accepted a texture size that is not a power of two";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("texture_size"), std::string::npos) << e.what();
  }
}

TEST(PhotoLibrary, ReadsThePhotographsSetupUnpacks) {
  const fs::path ufoai = fs::path(EGO3DPOSE_SOURCE_DIR) / "data" / "photos" / "ufoai" / "textures";
  if (!fs::exists(ufoai)) GTEST_SKIP() << "no " << ufoai << " (scripts/setup.sh unpacks it)";
  PhotoLibraryConfig config;
  config.floors = {(ufoai / "tex_buildings" / "carpet*").string()};
  config.walls = {(ufoai / "tex_mattn" / "wall*").string()};
  const PhotoLibrary library = PhotoLibrary::load(config, "/");
  EXPECT_GT(library.floors().size(), 5u);
  EXPECT_GT(library.walls().size(), 5u);
  for (const cv::Mat& m : library.floors()) {
    EXPECT_EQ(m.type(), CV_8UC3);
    EXPECT_EQ(m.cols, 256);
  }
}

}  // namespace
}  // namespace ego3dpose::sim
