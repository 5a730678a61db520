// The photo library: entries name files, folders or globs; floors become square RGB textures of
// the configured size; an unreadable image is skipped, and a list that names nothing readable is
// an error naming its key. One test reads the photographs setup.sh unpacks, when they are there.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/photo_library.hpp>
#include <ego3dpose/sim/renderer.hpp>
#include <ego3dpose/sim/synth.hpp>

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

// The mean colour of a texture, RGB.
cv::Scalar mean_rgb(const cv::Mat& texture) {
  return cv::mean(texture);
}

TEST(PhotoLibrary, DressesRoomsWithSeamlessTintedPhotos) {
  test::TempDir dir;
  // A floor photo with a gradient (so turning and mirroring show), a ground and a wall photo.
  cv::Mat gradient(64, 64, CV_8UC3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      gradient.at<cv::Vec3b>(y, x) = cv::Vec3b(0, static_cast<uint8_t>(4 * x), 200);  // BGR
  ASSERT_TRUE(cv::imwrite(dir.file("floor.png"), gradient));
  write_image(dir.path() / "ground.png", 64, 64, {0, 160, 0});
  write_image(dir.path() / "wall.png", 64, 64, {180, 0, 0});
  PhotoLibraryConfig config;
  config.floors = {dir.file("floor.png")};
  config.grounds = {dir.file("ground.png")};
  config.walls = {dir.file("wall.png")};
  config.texture_size = 64;
  const PhotoLibrary library = PhotoLibrary::load(config, "");

  Environment room;
  room.indoor = true;
  std::mt19937_64 rng(4);
  dress_with_photos(room, library, rng);
  ASSERT_EQ(room.floor_texture.size(), cv::Size(64, 64));
  EXPECT_NEAR(mean_rgb(room.floor_texture)[0], 200, 200 * 0.11) << "red from the floor photo";
  EXPECT_NEAR(mean_rgb(room.wall_texture)[2], 180, 180 * 0.11) << "blue from the wall photo";
  EXPECT_GE(room.floor_tile_m, 0.8);
  EXPECT_LE(room.floor_tile_m, 2.0);
  // Seamless: the tile's opposite edges are mirror images, so they meet without a step.
  const cv::Mat& t = room.floor_texture;
  EXPECT_EQ(cv::norm(t.col(0), t.col(63), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(t.row(0), t.row(63), cv::NORM_INF), 0.0);

  Environment outdoors;
  outdoors.indoor = false;
  std::mt19937_64 rng2(4);
  dress_with_photos(outdoors, library, rng2);
  EXPECT_NEAR(mean_rgb(outdoors.floor_texture)[1], 160, 160 * 0.11) << "outdoors: the ground";
}

TEST(PhotoLibrary, TheGeneratorDressesItsShareOfRoomsTheSameEveryTime) {
  test::TempDir dir;
  write_image(dir.path() / "floor.png", 64, 64, {0, 0, 250});
  const StereoRig rig =
      load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
  auto small = [](const CameraModel& c) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, 64, false),
                                     preproc::PreprocConfig{})
        .output_camera(c);
  };
  SynthConfig config;
  config.motion_paths.clear();
  const SynthGenerator plain(config, rig, small(*rig.left), small(*rig.right), 3);
  config.photos.floors = {dir.file("floor.png")};
  config.photos.grounds = {dir.file("floor.png")};
  config.photos.fraction = 0.5;
  config.photos.texture_size = 64;
  const SynthGenerator dressed(config, rig, small(*rig.left), small(*rig.right), 3);
  int with_photo = 0;
  for (int i = 0; i < 40; ++i) {
    const Sequence a = plain.make_sequence(i), b = dressed.make_sequence(i);
    EXPECT_EQ(a.motion_id, b.motion_id) << "photos leave the plan as it was";
    EXPECT_EQ(a.environment.name, b.environment.name);
    const bool photo = b.environment.floor_texture.size() == cv::Size(64, 64) &&
                       mean_rgb(b.environment.floor_texture)[0] > 200;
    with_photo += photo ? 1 : 0;
    const Sequence again = dressed.make_sequence(i);
    EXPECT_EQ(cv::norm(again.environment.floor_texture, b.environment.floor_texture, cv::NORM_INF),
              0.0);
  }
  EXPECT_GT(with_photo, 5);
  EXPECT_LT(with_photo, 35);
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
