// The generator's plan: splits by motion and subject, sequence layout, sensor models, config
// and joint-map errors that name their file.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <unistd.h>

#include <ego3dpose/core/attitude.hpp>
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

TEST(Splits, TakePatternsMatchWholeStems) {
  EXPECT_TRUE(matches_any_pattern("006_12", {"006_*"}));
  EXPECT_TRUE(matches_any_pattern("Boxing_Toes", {"002_*", "Boxing_Toes"}));
  EXPECT_TRUE(matches_any_pattern("01_03", {"0?_0?"}));
  EXPECT_TRUE(matches_any_pattern("a_b_c", {"*_*_c"}));
  EXPECT_FALSE(matches_any_pattern("1006_12", {"006_*"}));  // the whole stem, not a part
  EXPECT_FALSE(matches_any_pattern("006", {"006_*"}));
  EXPECT_FALSE(matches_any_pattern("Boxing_Toes2", {"Boxing_Toes"}));
  EXPECT_FALSE(matches_any_pattern("anything", {}));
}

// Debian's assimp-testmodels takes (setup.sh installs them): 01_01, 01_03 and Boxing_Toes.
const char* kAssimpBvh = "/usr/share/assimp/models/BVH";

SynthGenerator small_generator(const SynthConfig& config, uint64_t seed) {
  const StereoRig rig = default_rig();
  auto small = [](const CameraModel& c) {
    return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, 64, false),
                                     preproc::PreprocConfig{})
        .output_camera(c);
  };
  return SynthGenerator(config, rig, small(*rig.left), small(*rig.right), seed);
}

TEST(Imu, ASequencesImuAgreesWithItsFramesDevicePosesAndIsTheSubjects) {
  // Issue 35: the samples cover the frames' timeline at rate_hz, and gravity tracked from them
  // by the attitude filter matches each frame's device pose.
  SynthConfig config;
  config.frames_per_sequence = 40;
  const SynthGenerator generator = small_generator(config, 2027);
  const Sequence seq = generator.make_sequence(3);
  const std::vector<ImuSample> samples = generator.imu_samples(seq, 40);
  const double last_s = 39.0 * config.frame_stride / config.fps;
  ASSERT_EQ(samples.size(), static_cast<size_t>(std::floor(last_s * config.imu.rate_hz)) + 1);
  EXPECT_EQ(samples.front().t_ns, 0);
  AttitudeFilter filter;
  size_t next = 0;
  double worst = 0;
  for (size_t f = 0; f < 40; ++f) {
    const auto t = static_cast<int64_t>(
        std::llround(1e9 * static_cast<double>(f) * config.frame_stride / config.fps));
    while (next < samples.size() && samples[next].t_ns <= t)
      filter.update(samples[next++]);
    if (t < 1'000'000'000) continue;  // levelling and learning the bias
    const Eigen::Isometry3d T =
        world_from_head(seq.clip.frames[seq.frame_indices[f]]) * seq.T_head_from_device;
    const Eigen::Vector3d down = T.linear().transpose() * -Eigen::Vector3d::UnitZ();
    worst = std::max(worst, std::acos(std::clamp(down.dot(filter.down_in_device()), -1.0, 1.0)));
  }
  // The frames' poses carry the per-frame motion noise the IMU's smoothed path does not: the
  // two agree within a few degrees (0.5-2.4° in this sequence).
  EXPECT_LT(worst * 180.0 / M_PI, 5.0);
  // Deterministic, and the same unit (turn-on bias) for the same subject.
  const std::vector<ImuSample> again = generator.imu_samples(seq, 40);
  EXPECT_EQ(again.back().gyro_rad_s, samples.back().gyro_rad_s);
  EXPECT_TRUE(generator.imu_samples(seq, 0).empty());
}

TEST(Splits, UnseenTakesAreInNoOtherSplitAndWornByTestSubjects) {
  if (!std::filesystem::exists(kAssimpBvh)) GTEST_SKIP() << "no " << kAssimpBvh;
  SynthConfig config;
  config.motion_paths = {kAssimpBvh};
  config.unseen_takes = {"01_03"};
  config.unseen_fraction = 0.25;
  config.subjects = 30;
  const SynthGenerator gen = small_generator(config, 77);
  EXPECT_EQ(gen.unseen_take_ids(), std::vector<std::string>{"01_03"});
  for (Split other : {Split::kTrain, Split::kValidation, Split::kTest}) {
    const auto ids = gen.take_ids(other);
    EXPECT_EQ(std::count(ids.begin(), ids.end(), "01_03"), 0) << split_name(other);
  }
  std::map<std::string, std::set<Split>> subject_splits;
  std::map<Split, int> counts;
  for (int i = 0; i < 200; ++i) {
    const Sequence seq = gen.make_sequence(i);
    EXPECT_EQ(seq.split, gen.sequence_split(i));
    ++counts[seq.split];
    subject_splits[seq.subject.id].insert(seq.split);
    // Every unseen sequence is the held-out take (never procedural), and no other one is.
    EXPECT_EQ(seq.split == Split::kUnseen, seq.motion_id == "motion:01_03") << seq.motion_id;
  }
  EXPECT_GT(counts[Split::kUnseen], 30);  // 25 % of 200, drawn
  EXPECT_LT(counts[Split::kUnseen], 70);
  EXPECT_GT(counts[Split::kTrain], 100);
  for (const auto& [id, splits] : subject_splits) {
    // Unseen takes are worn by the test split's subjects only: a body seen in training never
    // appears in the unseen split.
    if (splits.count(Split::kUnseen)) {
      EXPECT_EQ(splits.count(Split::kTrain) + splits.count(Split::kValidation), 0u) << id;
    }
  }
  EXPECT_EQ(std::string(split_name(Split::kUnseen)), "unseen");
}

TEST(Splits, NoUnseenTakeLeavesThePlanAsItWas) {
  if (!std::filesystem::exists(kAssimpBvh)) GTEST_SKIP() << "no " << kAssimpBvh;
  // The benchmarks rendered before the unseen split existed must render the same again.
  SynthConfig config;
  config.motion_paths = {kAssimpBvh};
  const SynthGenerator before = small_generator(config, 5);
  config.unseen_takes = {"no_such_take_*"};
  const SynthGenerator after = small_generator(config, 5);
  EXPECT_TRUE(after.unseen_take_ids().empty());
  for (int i = 0; i < 60; ++i) {
    const Sequence a = before.make_sequence(i), b = after.make_sequence(i);
    ASSERT_EQ(a.split, b.split) << i;
    EXPECT_EQ(a.motion_id, b.motion_id) << i;
    EXPECT_EQ(a.subject.id, b.subject.id) << i;
    EXPECT_EQ(a.clip.frames.back().p_world[kHead], b.clip.frames.back().p_world[kHead]) << i;
  }
}

TEST(Splits, TrainTakeFractionKeepsAStableShareOfTrainingTakes) {
  if (!std::filesystem::exists(kAssimpBvh)) GTEST_SKIP() << "no " << kAssimpBvh;
  SynthConfig config;
  config.motion_paths = {kAssimpBvh};
  const SynthGenerator all = small_generator(config, 5);
  const auto train = all.take_ids(Split::kTrain);
  ASSERT_FALSE(train.empty());
  config.train_take_fraction = 1e-6;  // keeps (almost surely) none of them
  const SynthGenerator none = small_generator(config, 5);
  EXPECT_TRUE(none.take_ids(Split::kTrain).empty());
  // Validation and test keep all of theirs.
  EXPECT_EQ(none.take_ids(Split::kValidation), all.take_ids(Split::kValidation));
  EXPECT_EQ(none.take_ids(Split::kTest), all.take_ids(Split::kTest));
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
  for (const char* text :
       {"unseen_fraction: 1.5\n", "train_take_fraction: 0\n", "unseen_takes: [\"\"]\n"}) {
    ConfigReader reader = ConfigReader::from_string(text, "synth.yaml");
    SynthConfig d;
    EXPECT_THROW(d.load(reader), ConfigError) << text;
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
