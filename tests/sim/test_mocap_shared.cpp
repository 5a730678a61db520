// Readers and retargeting on the real mocap files: ../shared/data (CC3 CMU takes, DeepMimic) and
// the cgspeed CMU takes of Debian's assimp-testmodels. Exits 77 (skipped) without ../shared/data.
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include <ego3dpose/sim/motion.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {
namespace {

namespace fs = std::filesystem;

std::string shared_mocap() {
  const fs::path dir = fs::path(EGO3DPOSE_SHARED_DIR) / "data" / "mocap";
  if (!fs::exists(dir)) {
    std::printf("no %s: skipping\n", dir.c_str());
    std::exit(77);
  }
  return dir.string();
}

const std::vector<JointMap>& maps() {
  static const std::vector<JointMap> m =
      load_joint_maps(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/synth");
  return m;
}

double bone(const BodyPose& p, int j) {
  return (p.p_world[static_cast<size_t>(j)] - p.p_world[static_cast<size_t>(body_joint_parent(j))])
      .norm();
}

// Retargets, then checks what every retargeted clip must satisfy.
void check_clip(const SourceMotion& motion, const std::string& expected_map,
                bool starts_upright = true, bool walks = false) {
  const JointMap& map = detect_joint_map(motion, maps());
  EXPECT_EQ(map.name, expected_map) << motion.source;
  RetargetOptions options;
  options.lengths = default_bone_lengths(1.8);
  const MotionClip clip = retarget(resample(motion, 30.0), map, options);
  ASSERT_GT(clip.frames.size(), 10u);
  double head_above = 0;
  for (const auto& f : clip.frames) {
    for (int j = 1; j < kNumBodyJoints; ++j) {
      ASSERT_NEAR(bone(f, j), options.lengths[static_cast<size_t>(j)], 1e-9) << body_joint_name(j);
    }
    head_above += f.p_world[kHead].z() > f.p_world[kPelvis].z() ? 1 : 0;
  }
  // Upright most of the time (the clips include crawls and rolls, so not always).
  EXPECT_GT(head_above / static_cast<double>(clip.frames.size()), 0.5) << motion.source;
  // Walking frames put the head joint at its standing height (1.8 m person: 1.8·1.60/1.75)
  // and the feet on the ground.
  if (walks) {
    const BodyPose& mid = clip.frames[clip.frames.size() / 2];
    EXPECT_NEAR(mid.p_world[kHead].z(), 1.8 * 1.60 / 1.75, 0.2) << motion.source;
    EXPECT_NEAR(std::min(mid.p_world[kBallL].z(), mid.p_world[kBallR].z()), 0.03, 0.1)
        << motion.source;
  }
  // Left is left: in the first frame the left hip is on the body's left of the head frame.
  const BodyPose& f0 = clip.frames.front();
  const Eigen::Vector3d left_axis = f0.R_world_head.toRotationMatrix().col(1);
  EXPECT_GT(left_axis.dot(f0.p_world[kThighL] - f0.p_world[kThighR]), 0.0) << motion.source;
  // Head frame's z axis points roughly up when the actor stands.
  if (starts_upright) {
    EXPECT_GT(f0.R_world_head.toRotationMatrix().col(2).z(), 0.5) << motion.source;
  }
}

TEST(SharedMocap, Cc3BvhTakes) {
  const std::string dir = shared_mocap() + "/cmu";
  for (const char* name : {"002_01.bvh", "007_01.bvh"}) {
    const SourceMotion m = read_bvh(dir + "/" + name);
    EXPECT_NEAR(m.frame_time_s, 1.0 / 60.0, 1e-4);
    EXPECT_GT(m.joints.size(), 90u);
    check_clip(m, "cc3", true, /*walks=*/true);  // both takes are walks
  }
}

TEST(SharedMocap, DeepMimicClips) {
  const std::string dir = shared_mocap() + "/deepmimic";
  for (const char* name : {"humanoid3d_walk.txt", "humanoid3d_punch.txt"}) {
    const SourceMotion m = read_deepmimic(dir + "/" + name);
    EXPECT_NEAR(m.frame_time_s, 1.0 / 30.0, 1e-3);
    check_clip(m, "deepmimic", true, std::string(name) == "humanoid3d_walk.txt");
  }
  check_clip(read_deepmimic(dir + "/humanoid3d_crawl.txt"), "deepmimic", /*starts_upright=*/false);
}

TEST(SystemMocap, AssimpCgspeedTakes) {
  const fs::path dir = "/usr/share/assimp/models/BVH";
  if (!fs::exists(dir / "01_01.bvh")) GTEST_SKIP() << "assimp-testmodels not installed";
  const SourceMotion m = read_bvh((dir / "01_01.bvh").string());
  EXPECT_NEAR(m.frame_time_s, 1.0 / 120.0, 1e-5);
  check_clip(m, "cgspeed");
  check_clip(read_bvh((dir / "Boxing_Toes.bvh").string()), "mocap_boxing");
}

}  // namespace
}  // namespace ego3dpose::sim
