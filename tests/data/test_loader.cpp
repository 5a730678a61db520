// DatasetSource and BatchLoader on a small dataset the test writes in the UnrealEgo layout:
// samples carry the preprocessed images and targets, corrupt and missing files are skipped and
// counted, batches come in a seeded order.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

// A 1024×1024 UnrealEgo-style dataset of `frames` frames (cm JSON, like the real one).
fs::path write_fixture(int frames) {
  const fs::path root =
      fs::temp_directory_path() / ("ego3dpose_loader_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const fs::path seq = root / "Env" / "Day" / "H" / "G" / "024" / "Punch";
  fs::create_directories(seq / "json");
  fs::create_directories(seq / "fisheye_final_image" / "camera_left");
  fs::create_directories(seq / "fisheye_final_image" / "camera_right");
  for (int f = 0; f < frames; ++f) {
    std::string text = R"({"ground_z_value": 0, "joints": {)";
    int k = 0;
    for (const auto& j : unrealego_skeleton().joints()) {
      // 2D on a diagonal; 3D in cm.
      const double u = 100 + 50 * k + f, v = 120 + 40 * k;
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    R"("%s": {"camera_left_pts3d": [%d, %d, 50], "camera_right_pts3d": [%d, %d, 50],
                       "camera_left_pts2d": [%f, %f], "camera_right_pts2d": [%f, %f]},)",
                    j.name.c_str(), 2 * k + f, 3 * k, 2 * k + f - 10, 3 * k, u, v, u - 20, v);
      text += buf;
      ++k;
    }
    text += R"("pelvis": {"camera_left_pts3d": [0, 60, 40], "camera_right_pts3d": [-10, 60, 40],
                "camera_left_pts2d": [512, 900], "camera_right_pts2d": [480, 900]}}})";
    std::ofstream(seq / "json" / ("frame_" + std::to_string(f) + ".json")) << text;
    cv::Mat img(1024, 1024, CV_8UC3, cv::Scalar(10 * f, 128, 255));
    cv::imwrite(
        (seq / "fisheye_final_image" / "camera_left" / ("frame_" + std::to_string(f) + ".png"))
            .string(),
        img);
    cv::imwrite(
        (seq / "fisheye_final_image" / "camera_right" / ("frame_" + std::to_string(f) + ".png"))
            .string(),
        img);
  }
  std::ofstream(root / "train.txt") << "./UnrealEgoData/Env/Day/H/G/024/Punch\n";
  return root;
}

TEST(DatasetSource, MakesPreprocessedSamplesWithTargets) {
  const fs::path root = write_fixture(3);
  const auto source = DatasetSource::open(root.string(), "train");
  ASSERT_EQ(source->size(), 3u);
  const StereoSample s = source->load(1);
  EXPECT_EQ(s.image_size, 256);
  ASSERT_EQ(s.images[0].size(), 3u * 256 * 256);
  // Pixel (B,G,R) = (10, 128, 255) → RGB planes normalised with ImageNet statistics.
  EXPECT_NEAR(s.images[0][0], (255.0f / 255.0f - 0.485f) / 0.229f, 1e-4);
  EXPECT_NEAR(s.images[0][2 * 256 * 256], (10.0f / 255.0f - 0.406f) / 0.225f, 1e-4);
  // Pelvis-relative pose in metres.
  ASSERT_EQ(s.pose_local_m.size(), 48u);
  EXPECT_NEAR(s.pose_local_m[3 * 4 + 0], 0.08 + 0.01 - 0.0, 1e-6);  // joint 4: x = (2·4 + 1) cm
  EXPECT_NEAR(s.pose_local_m[3 * 4 + 1], 0.12 - 0.60, 1e-6);
  EXPECT_NEAR(s.pose_local_m[3 * 4 + 2], 0.50 - 0.40, 1e-6);
  EXPECT_EQ(s.limb_directions.size(), 14u * 3);
  EXPECT_EQ(s.category, "024");
  EXPECT_TRUE(s.down_left.empty());  // a real UnrealEgo file has no camera poses: down unknown
  // The joint heatmap of joint 3 (channel 2) peaks where its 1024-pixel label lands at 64×64.
  const auto& hm = s.targets[0].joint_heatmaps;
  ASSERT_EQ(hm.size(), 15u * 64 * 64);
  const size_t channel = 2;
  const auto begin = hm.begin() + static_cast<long>(channel * 64 * 64);
  const auto peak = std::max_element(begin, begin + 64 * 64) - begin;
  const double u = 100 + 50 * 3 + 1, v = 120 + 40 * 3;
  EXPECT_EQ(peak % 64, static_cast<long>(std::floor(((u + 0.5) / 4 - 0.5) / 4)));
  EXPECT_EQ(peak / 64, static_cast<long>(std::floor(((v + 0.5) / 4 - 0.5) / 4)));
  fs::remove_all(root);
}

TEST(DatasetSource, PoseAloneComesFromTheJsonWithoutTheImages) {
  const fs::path root = write_fixture(3);
  const auto source = DatasetSource::open(root.string(), "train");
  const std::vector<float> whole = source->load(2).pose_local_m;
  // The statistics pass reads poses only: it must work, and agree, without any image.
  fs::remove_all(root / "Env" / "Day" / "H" / "G" / "024" / "Punch" / "fisheye_final_image");
  EXPECT_THROW(source->load(2), DatasetError);
  EXPECT_EQ(source->pose_local_m(2), whole);
  EXPECT_NE(source->pose_local_m(1), whole);
  fs::remove_all(root);
}

TEST(BatchLoader, SkipsAndCountsBadFilesAndKeepsGoing) {
  const fs::path root = write_fixture(10);
  const fs::path seq = root / "Env" / "Day" / "H" / "G" / "024" / "Punch";
  std::ofstream(seq / "fisheye_final_image" / "camera_left" / "frame_3.png") << "not a png";
  fs::remove(seq / "fisheye_final_image" / "camera_right" / "frame_7.png");
  std::ofstream(seq / "json" / "frame_5.json") << "{broken";
  const auto source = DatasetSource::open(root.string(), "train");
  try {
    source->load(3);
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("camera_left/frame_3.png"), std::string::npos) << e.what();
  }
  LoaderOptions options;
  options.batch_size = 4;
  options.threads = 2;
  options.seed = 42;
  BatchLoader loader(*source, options);
  std::vector<std::string> first_order;
  for (int epoch = 0; epoch < 2; ++epoch) {
    loader.start_epoch(epoch);
    std::vector<StereoSample> batch;
    std::set<std::string> seen;
    std::vector<std::string> order;
    while (loader.next(batch)) {
      EXPECT_LE(batch.size(), 4u);
      for (const auto& s : batch) {
        seen.insert(s.id);
        order.push_back(s.id);
      }
    }
    EXPECT_EQ(seen.size(), 7u);
    if (epoch == 0)
      first_order = order;
    else
      EXPECT_NE(order, first_order);  // reshuffled per epoch
  }
  EXPECT_EQ(loader.skipped(), 6u);  // 3 bad frames, twice
  // Same seed and epoch: same order.
  BatchLoader again(*source, options);
  again.start_epoch(0);
  std::vector<StereoSample> batch;
  std::vector<std::string> order;
  while (again.next(batch)) {
    for (const auto& s : batch)
      order.push_back(s.id);
  }
  EXPECT_EQ(order, first_order);
  fs::remove_all(root);
}

TEST(DatasetSource, ReadsOurLayoutWithItsRigFile) {
  // Our synthetic layout: metres, 256×256 images stored directly, rig.yaml at the root.
  const fs::path root =
      fs::temp_directory_path() / ("ego3dpose_ours_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const std::string rel = "room_001/S001/020/walk_00000";
  const fs::path seq = root / rel;
  fs::create_directories(seq / "json");
  fs::create_directories(seq / "fisheye_final_image" / "camera_left");
  fs::create_directories(seq / "fisheye_final_image" / "camera_right");
  StereoRig rig;
  KannalaBrandtCamera::Params p;
  p.width = p.height = 256;
  p.fx = p.fy = 77.2;
  p.cx = p.cy = 127.5;
  p.image_circle_radius = 128;
  rig.name = "test-256";
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  rig.T_device_from_right.translation() = Eigen::Vector3d(0.1, 0, 0);
  save_rig(rig, (root / "rig.yaml").string());
  FrameRecord r;
  r.image_width = r.image_height = 256;
  r.category = "walk";
  r.unrealego_category = "020";
  int k = 0;
  for (const auto& j : unrealego_skeleton().joints()) {
    JointRecord jr;
    jr.pts3d[0] = Eigen::Vector3d(0.01 * k, 0.5, 0.3);
    jr.pts3d[1] = jr.pts3d[0] - Eigen::Vector3d(0.1, 0, 0);
    jr.pts2d[0] = Eigen::Vector2d(40.0 + 10 * k, 60.0 + 5 * k);
    jr.pts2d[1] = jr.pts2d[0] - Eigen::Vector2d(8, 0);
    r.joints[j.name] = jr;
    ++k;
  }
  JointRecord pelvis;
  pelvis.pts3d[0] = Eigen::Vector3d(0.0, 0.8, 0.2);
  pelvis.pts3d[1] = Eigen::Vector3d(-0.1, 0.8, 0.2);
  r.joints["pelvis"] = pelvis;
  // The left camera looks level along the world's x (OpenCV axes: its y is the world's −z), so
  // down is its +y; tilted 30° down about its x axis, down leans towards its optical axis.
  r.T_world_from_cam[0].linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  r.T_world_from_cam[0].linear() =
      r.T_world_from_cam[0].linear() * Eigen::AngleAxisd(-M_PI / 6, Eigen::Vector3d::UnitX());
  write_frame_json((seq / "json" / "frame_0.json").string(), r);
  const cv::Mat img(256, 256, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::imwrite((seq / "fisheye_final_image" / "camera_left" / "frame_0.png").string(), img);
  cv::imwrite((seq / "fisheye_final_image" / "camera_right" / "frame_0.png").string(), img);
  write_split(root.string(), "train", {rel});
  const auto source = DatasetSource::open(root.string(), "train");
  ASSERT_EQ(source->size(), 1u);
  const StereoSample s = source->load(0);
  EXPECT_EQ(s.category, "020");
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 0], 0.05, 1e-6);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 1], -0.3, 1e-6);
  ASSERT_EQ(s.down_left.size(), 3U);
  EXPECT_NEAR(s.down_left[0], 0.0, 1e-6);
  EXPECT_NEAR(s.down_left[1], std::cos(M_PI / 6), 1e-6);
  EXPECT_NEAR(s.down_left[2], std::sin(M_PI / 6), 1e-6);
  // 256-pixel labels stay as they are: joint 5's heatmap (channel 4) peaks at ⌊p / 4⌋.
  const auto& hm = s.targets[1].joint_heatmaps;
  const auto begin = hm.begin() + 4 * 64 * 64;
  const auto peak = std::max_element(begin, begin + 64 * 64) - begin;
  EXPECT_EQ(peak % 64, static_cast<long>((40.0 + 50 - 8) / 4));
  EXPECT_EQ(peak / 64, static_cast<long>((60.0 + 25) / 4));

  // An image the rig does not describe is an error naming both sizes, not a made-up camera
  // (training would see other crops than serving).
  const cv::Mat wide(256, 320, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::imwrite((seq / "fisheye_final_image" / "camera_right" / "frame_0.png").string(), wide);
  try {
    (void)source->load(0);
    ADD_FAILURE() << "a 320x256 image loaded with a 256x256 rig";
  } catch (const DatasetError& e) {
    const std::string what = e.what();
    EXPECT_NE(
        what.find("camera_right/frame_0.png: the image is 320x256 but the right camera of rig"),
        std::string::npos)
        << what;
    EXPECT_NE(what.find("rig.yaml is 256x256"), std::string::npos) << what;
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace ego3dpose::data
