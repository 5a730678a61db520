// The generator's plan: splits by motion and subject, sequence layout, sensor models, config
// and joint-map errors that name their file.
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <unistd.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {
namespace {

StereoRig default_rig() {
  return load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
}

TEST(Splits, NoMotionOrSubjectIsSharedBetweenSplits) {
  const StereoRig rig = default_rig();
  SynthConfig config;
  config.motion_paths.clear();
  config.subjects = 30;
  auto small = [](const CameraModel& c) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, 64, false),
                                     preproc::PreprocConfig{})
        .output_camera(c);
  };
  SynthGenerator gen(config, rig, small(*rig.left), small(*rig.right), 77);
  std::map<std::string, std::set<Split>> subject_splits, motion_splits;
  std::map<Split, int> counts;
  for (int i = 0; i < 300; ++i) {
    const Sequence seq = gen.make_sequence(i);
    subject_splits[seq.subject.id].insert(seq.split);
    motion_splits[seq.motion_id].insert(seq.split);
    ++counts[seq.split];
    EXPECT_EQ(seq.frame_indices.size(), static_cast<size_t>(config.frames_per_sequence));
    EXPECT_LT(seq.frame_indices.back(), seq.clip.frames.size());
    // <environment>/<subject>/<category id>/<motion>_<index>
    const std::string path = seq.relative_path();
    EXPECT_EQ(std::count(path.begin(), path.end(), '/'), 3) << path;
    EXPECT_NE(path.find("/" + seq.subject.id + "/"), std::string::npos) << path;
  }
  for (const auto& [id, splits] : subject_splits)
    EXPECT_EQ(splits.size(), 1u) << id;
  for (const auto& [id, splits] : motion_splits)
    EXPECT_EQ(splits.size(), 1u) << id;
  // Roughly 80/10/10.
  EXPECT_GT(counts[Split::kTrain], 180);
  EXPECT_GT(counts[Split::kValidation], 10);
  EXPECT_GT(counts[Split::kTest], 10);
}

TEST(Sensor, EgoCapSizeKeepsTheLensAndCentresIt) {
  const StereoRig rig = default_rig();
  const auto cam = sensor_camera(*rig.left, "1280x1024");
  EXPECT_EQ(cam->width(), 1280);
  EXPECT_EQ(cam->height(), 1024);
  EXPECT_NEAR(cam->principal_point().x(), rig.left->principal_point().x() + 128, 1e-9);
  const Eigen::Vector3d p(0.2, 0.3, 0.5);
  EXPECT_NEAR((cam->project(p).pixel - rig.left->project(p).pixel - Eigen::Vector2d(128, 0)).norm(),
              0, 1e-9);
  EXPECT_EQ(sensor_camera(*rig.left, "1024x1024")->width(), 1024);
}

TEST(Rig, BaselineOverrideMovesBothCameras) {
  const StereoRig rig = default_rig();
  SynthConfig config;
  config.motion_paths.clear();
  config.baseline_m = 0.14;
  auto small = [](const CameraModel& c) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, 64, false),
                                     preproc::PreprocConfig{})
        .output_camera(c);
  };
  SynthGenerator gen(config, rig, small(*rig.left), small(*rig.right), 1);
  EXPECT_NEAR(gen.rig().baseline_m(), 0.14, 1e-12);
  const RenderedFrame f = gen.render_frame(gen.make_sequence(0), 0, false, false);
  EXPECT_NEAR((f.views[0].p_joint_in_cam[3] - f.views[1].p_joint_in_cam[3]).norm(), 0.14, 1e-9);
}

TEST(Config, LoadsAndRejectsBadValuesNamingTheKey) {
  ConfigReader ok = ConfigReader::from_string(
      "frames_per_sequence: 10\nmotion_paths: [a, b]\nmount: {extra_pitch_deg: 5}\n"
      "subject: {min_height_m: 1.6, max_height_m: 1.9}\n",
      "synth.yaml");
  SynthConfig c;
  c.load(ok);
  EXPECT_EQ(c.frames_per_sequence, 10);
  EXPECT_EQ(c.motion_paths.size(), 2u);
  EXPECT_DOUBLE_EQ(c.mount.extra_pitch_deg, 5.0);
  EXPECT_DOUBLE_EQ(c.subject_options.max_height_m, 1.9);
  ConfigReader bad = ConfigReader::from_string("image_mode: fancy\n", "synth.yaml");
  try {
    SynthConfig d;
    d.load(bad);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("synth.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("image_mode"), std::string::npos) << e.what();
  }
}

TEST(JointMaps, BuiltInMapsLoadAndBadOnesNameTheFile) {
  const auto maps = load_joint_maps(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/synth");
  std::set<std::string> names;
  for (const auto& m : maps)
    names.insert(m.name);
  for (const char* n : {"cc3", "cgspeed", "deepmimic", "mocap_boxing"})
    EXPECT_EQ(names.count(n), 1u) << n;
  const auto file = std::filesystem::temp_directory_path() /
                    ("joint_map_bad_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(file) << "name: bad\nhead_joint: Head\njoints:\n  pelvis: Hips\n";
  try {
    load_joint_map(file.string());
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("spine_03"), std::string::npos) << e.what();
  }
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace ego3dpose::sim
