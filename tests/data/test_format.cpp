// Dataset formats: our frame JSON round trip, real UnrealEgo files (centimetres, extra bones),
// split files, natural sort, EuRoC/TUM-VI sequences; errors name the file.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("ego3dpose_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

FrameRecord sample_record() {
  FrameRecord r;
  r.has_visibility = true;
  r.ground_z_m = 0.0;
  r.category = "walk";
  r.unrealego_category = "020";
  r.subject = "S001";
  r.environment = "room_001";
  r.motion = "motion:proc_walk_1";
  r.image_width = r.image_height = 256;
  r.timestamp_ns = 123456789;
  r.T_world_from_device.translation() = Eigen::Vector3d(1, 2, 1.6);
  r.T_world_from_cam[1].linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  int k = 0;
  for (const auto& j : unrealego_skeleton().joints()) {
    JointRecord jr;
    jr.trans = Eigen::Vector3d(0.1 * k, 0.2, 1.0 + 0.01 * k);
    jr.pts3d[0] = Eigen::Vector3d(0.05 + 0.01 * k, 0.3 + 0.02 * k, 0.4);
    jr.pts3d[1] = jr.pts3d[0] - Eigen::Vector3d(0.1, 0, 0);
    jr.pts2d[0] = Eigen::Vector2d(100.25 + k, 150.5 + 2 * k);
    jr.pts2d[1] = Eigen::Vector2d(90.125 + k, 151.0 + 2 * k);
    jr.in_view = {true, k % 3 != 0};
    jr.occluded = {k % 4 == 0, false};
    r.joints[j.name] = jr;
    ++k;
  }
  JointRecord pelvis;
  pelvis.pts3d[0] = Eigen::Vector3d(0.0, 0.6, 0.3);
  pelvis.pts3d[1] = Eigen::Vector3d(-0.1, 0.6, 0.3);
  r.joints["pelvis"] = pelvis;
  return r;
}

TEST(FrameJson, RoundTripKeepsEveryField) {
  const FrameRecord r = sample_record();
  const fs::path dir = temp_dir("json");
  write_frame_json((dir / "frame_0.json").string(), r);
  const FrameRecord b = read_frame_json((dir / "frame_0.json").string());
  EXPECT_EQ(b.category, "walk");
  EXPECT_EQ(b.unrealego_category, "020");
  EXPECT_EQ(b.subject, "S001");
  EXPECT_EQ(b.timestamp_ns, 123456789);
  EXPECT_EQ(b.image_width, 256);
  EXPECT_TRUE(b.has_visibility);
  EXPECT_TRUE(b.T_world_from_device.isApprox(r.T_world_from_device));
  EXPECT_TRUE(b.T_world_from_cam[1].isApprox(r.T_world_from_cam[1]));
  ASSERT_EQ(b.joints.size(), 17u);
  for (const auto& [name, jr] : r.joints) {
    const JointRecord& o = b.joints.at(name);
    for (size_t v = 0; v < 2; ++v) {
      EXPECT_EQ(o.pts3d[v], jr.pts3d[v]) << name;
      EXPECT_EQ(o.pts2d[v], jr.pts2d[v]) << name;
      EXPECT_EQ(o.in_view[v], jr.in_view[v]) << name;
      EXPECT_EQ(o.occluded[v], jr.occluded[v]) << name;
    }
    EXPECT_EQ(o.trans, jr.trans);
  }
  EXPECT_EQ(b.pts3d(1, "x").size(), 16u);
  fs::remove_all(dir);
}

TEST(FrameJson, ReadsRealUnrealEgoCentimetres) {
  // UnrealEgo's own layout: cm, no units key, more bones than we use.
  std::string text = R"({"ground_z_value": 12.5, "joints": {)";
  for (const auto& j : unrealego_skeleton().joints()) {
    text += "\"" + j.name + R"(": {"trans": [100, 200, 300], "camera_left_pts3d": [10, 20, 30],
      "camera_right_pts3d": [0, 20, 30], "camera_left_pts2d": [648.1, 785.5],
      "camera_right_pts2d": [500, 785.5]},)";
  }
  text +=
      R"("pelvis": {"trans": [0,0,0], "camera_left_pts3d": [0, 50, 40], "camera_right_pts3d": [-10, 50, 40],
      "camera_left_pts2d": [511, 900], "camera_right_pts2d": [400, 900]},
    "spine_01": {"trans": [1, 2, 3]}}})";
  const FrameRecord r = parse_frame_json(text, "frame_3.json");
  EXPECT_DOUBLE_EQ(r.ground_z_m, 0.125);
  EXPECT_FALSE(r.has_visibility);
  EXPECT_EQ(r.joints.count("spine_01"), 0u);  // incomplete extra bones are ignored
  const auto pts = r.pts3d(0, "frame_3.json");
  EXPECT_NEAR((pts[4] - Eigen::Vector3d(0.1, 0.2, 0.3)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((r.pelvis(1, "f") - Eigen::Vector3d(-0.1, 0.5, 0.4)).norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(r.pts2d(0, "f")[0].x(), 648.1);
}

TEST(FrameJson, ErrorsNameTheFile) {
  auto message = [](const std::string& text) {
    try {
      parse_frame_json(text, "/data/seq/json/frame_7.json");
    } catch (const DatasetError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("{not json").rfind("/data/seq/json/frame_7.json: not valid JSON", 0), 0u);
  EXPECT_EQ(message(R"({"x": 1})").rfind("/data/seq/json/frame_7.json: no \"joints\"", 0), 0u);
  const std::string e3 = message(R"({"joints": {"hand_l": {"camera_left_pts3d": [1, 2]}}})");
  EXPECT_EQ(e3.rfind("/data/seq/json/frame_7.json:", 0), 0u) << e3;
  EXPECT_NE(e3.find("hand_l"), std::string::npos) << e3;
  const FrameRecord partial = parse_frame_json(R"({"joints": {}})", "p.json");
  try {
    partial.pts3d(0, "p.json");
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("p.json: joint 'head' missing"), std::string::npos);
  }
  EXPECT_THROW(read_frame_json("/nonexistent/frame_0.json"), DatasetError);
  // Fields of the wrong type are errors naming the file, not escaping JSON exceptions or
  // undefined behaviour (the fuzzer's finds, fuzz/corpus/frame_json/regression_*).
  const std::string joint =
      R"("hand_l": {"camera_left_pts3d": [1, 2, 3], "camera_left_pts2d": [1, 2],)"
      R"( "camera_right_pts3d": [1, 2, 3], "camera_right_pts2d": [1, 2], "camera_left_in_view": 7})";
  for (const std::string& bad : {std::string(R"({"units": 6.3e19, "joints": {}})"),
                                 std::string(R"({"image_size": [1024, 4.4e100], "joints": {}})"),
                                 std::string(R"({"image_size": [-3, 1024], "joints": {}})"),
                                 "{\"joints\": {" + joint + "}}"}) {
    const std::string m = message(bad);
    EXPECT_EQ(m.rfind("/data/seq/json/frame_7.json: ", 0), 0u) << bad << " -> " << m;
  }
}

TEST(Layout, SplitFilesAndNaturalOrder) {
  const fs::path root = temp_dir("layout");
  const fs::path seq = root / "Env" / "Day" / "Human" / "Glasses" / "026" / "Chip";
  fs::create_directories(seq / "json");
  for (int i : {10, 2, 1, 0}) {
    write_frame_json((seq / "json" / ("frame_" + std::to_string(i) + ".json")).string(),
                     sample_record());
  }
  {
    std::ofstream t(root / "train.txt");
    t << "./UnrealEgoData/Env/Day/Human/Glasses/026/Chip\n\n";
  }
  const auto frames = index_split(root.string(), "train");
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[0].stem, "frame_0");
  EXPECT_EQ(frames[2].stem, "frame_2");
  EXPECT_EQ(frames[3].stem, "frame_10");
  EXPECT_EQ(frames[0].category_id, "026");
  EXPECT_EQ(frames[3].image_paths[1],
            (seq / "fisheye_final_image" / "camera_right" / "frame_10.png").string());
  write_split(root.string(), "test", {"a/b", "c/d"});
  const auto test = read_split(root.string(), "test");
  ASSERT_EQ(test.size(), 2u);
  EXPECT_EQ(test[1], (root / "c/d").string());
  try {
    read_split(root.string(), "validation");
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("validation.txt"), std::string::npos);
  }
  EXPECT_TRUE(natural_less("frame_9", "frame_10"));
  EXPECT_FALSE(natural_less("frame_10", "frame_9"));
  fs::remove_all(root);
}

TEST(Euroc, WriteThenReadASequence) {
  const fs::path root = temp_dir("euroc");
  StereoRig rig;
  KannalaBrandtCamera::Params p;
  p.width = 64;
  p.height = 48;
  p.fx = p.fy = 20.0;
  p.cx = 31.5;
  p.cy = 23.5;
  p.k1 = 0.01;
  p.k4 = -0.002;
  p.image_circle_radius = 24;
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  p.cx = 32.0;
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  rig.T_device_from_left.translation() = Eigen::Vector3d(-0.05, 0, 0);
  rig.T_device_from_right.translation() = Eigen::Vector3d(0.05, 0, 0);
  {
    EurocWriter w(root.string(), rig);
    for (int64_t t : {2000, 1000, 3000}) {
      cv::Mat img(48, 64, CV_8UC3, cv::Scalar(static_cast<double>(t / 1000), 0, 0));
      w.write_frame(t, img, img);
      w.write_ground_truth(t, "{}");
    }
    w.finish();
  }
  // Resuming sees the frames already there.
  EXPECT_TRUE(EurocWriter(root.string(), rig).has_frame(2000));
  const EurocSequence s = read_euroc(root.string());
  ASSERT_EQ(s.timestamps_ns, (std::vector<int64_t>{1000, 2000, 3000}));
  EXPECT_EQ(cv::imread(s.image_paths[1][2]).at<cv::Vec3b>(0, 0)[0], 3);
  EXPECT_FALSE(s.ground_truth_paths[0].empty());
  const auto& left = dynamic_cast<const KannalaBrandtCamera&>(*s.rig.left).params();
  EXPECT_DOUBLE_EQ(left.k1, 0.01);
  EXPECT_DOUBLE_EQ(left.k4, -0.002);
  EXPECT_DOUBLE_EQ(dynamic_cast<const KannalaBrandtCamera&>(*s.rig.right).params().cx, 32.0);
  EXPECT_NEAR(s.rig.baseline_m(), 0.1, 1e-12);
  EXPECT_EQ(s.unpaired, 0u);
  EXPECT_TRUE(s.imu.empty()) << "no imu0: a camera-only recording";
  // With an IMU, its samples come with the sequence; a bad row names imu0/data.csv's line.
  std::vector<ImuSample> imu(3);
  for (size_t i = 0; i < imu.size(); ++i) {
    imu[i].t_ns = 900 + 500 * static_cast<int64_t>(i);
    imu[i].accel_m_s2 = {0, 0, kGravity};
  }
  fs::create_directories(root / "mav0" / "imu0");
  write_imu_csv((root / "mav0" / "imu0" / "data.csv").string(), imu);
  const EurocSequence with_imu = read_euroc(root.string());
  ASSERT_EQ(with_imu.imu.size(), 3u);
  EXPECT_EQ(with_imu.imu[2].t_ns, 1900);
  {
    std::ofstream csv(root / "mav0" / "imu0" / "data.csv", std::ios::app);
    csv << "1800,0,0,0,0,0,9.8\n";  // before the last row
  }
  EXPECT_THROW(
      {
        try {
          read_euroc(root.string());
        } catch (const DatasetError& e) {
          EXPECT_NE(std::string(e.what()).find("imu0/data.csv:5"), std::string::npos) << e.what();
          throw;
        }
      },
      DatasetError);
  fs::remove(root / "mav0" / "imu0" / "data.csv");
  // A broken data.csv line is reported with file and line.
  {
    std::ofstream csv(root / "mav0" / "cam1" / "data.csv", std::ios::app);
    csv << "12x4,oops.png\n";
  }
  try {
    read_euroc(root.string());
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("cam1/data.csv:5"), std::string::npos) << e.what();
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace ego3dpose::data
