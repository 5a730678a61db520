// BVH / DeepMimic readers on hand-written files, malformed ones, resampling and the procedural
// generator (no shared data needed).
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include <ego3dpose/sim/motion.hpp>
#include <ego3dpose/sim/procedural.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::sim {
namespace {

const char* kTwoJointBvh = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 0 10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 5 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0
1 2 3 90 0 0 0 0 90
)";

std::string expect_error(const std::string& text, const std::string& name) {
  try {
    parse_bvh(text, name);
  } catch (const MotionError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for " << name;
  return "";
}

TEST(Bvh, ParsesHierarchyChannelsAndFrameTime) {
  const SourceMotion m = parse_bvh(kTwoJointBvh, "two.bvh");
  ASSERT_EQ(m.joints.size(), 3u);
  EXPECT_EQ(m.joints[1].name, "Arm");
  EXPECT_EQ(m.joints[2].name, "Arm_End");
  EXPECT_EQ(m.joints[2].parent, 1);
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.5);
  ASSERT_EQ(m.num_frames(), 2u);
  // Frame 0: root translated by (1, 2, 3); end site at (1+5, 2+10, 3).
  auto g0 = m.global_transforms(0);
  EXPECT_NEAR((g0[2].translation() - Eigen::Vector3d(6, 12, 3)).norm(), 0.0, 1e-9);
  // Frame 1: root Rz(90) maps the arm offset (0,10,0) to (-10,0,0); the arm's own Rz(90) on
  // top turns the end-site offset (5,0,0) by 180° in all, to (-5,0,0).
  auto g1 = m.global_transforms(1);
  EXPECT_NEAR((g1[1].translation() - Eigen::Vector3d(1 - 10, 2, 3)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((g1[2].translation() - Eigen::Vector3d(1 - 15, 2, 3)).norm(), 0.0, 1e-9);
}

TEST(Bvh, RotationOrderFollowsTheChannelList) {
  // Zrotation then Xrotation: R = Rz(90) * Rx(90). (0,1,0) -> Rx -> (0,0,1) -> Rz -> (0,0,1);
  // the other order would give (-1,0,0) -> ... differs.
  const std::string zx = R"(HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 2 Zrotation Xrotation
  End Site
  {
    OFFSET 0 1 0
  }
}
MOTION
Frames: 1
Frame Time: 0.1
90 90
)";
  std::string xz = zx;
  xz.replace(xz.find("Zrotation Xrotation"), 19, "Xrotation Zrotation");
  const Eigen::Vector3d a = parse_bvh(zx, "zx.bvh").global_transforms(0)[1].translation();
  const Eigen::Vector3d b = parse_bvh(xz, "xz.bvh").global_transforms(0)[1].translation();
  EXPECT_NEAR((a - Eigen::Vector3d(0, 0, 1)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((b - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0, 1e-9);
}

TEST(Bvh, MalformedFilesNameFileAndLine) {
  std::string missing_number = kTwoJointBvh;
  missing_number.replace(missing_number.find("OFFSET 0 10 0"), 13, "OFFSET 0 ten 0");
  EXPECT_NE(expect_error(missing_number, "bad1.bvh").find("bad1.bvh:8:"), std::string::npos);

  std::string short_frame = kTwoJointBvh;
  short_frame.replace(short_frame.find("1 2 3 90 0 0 0 0 90"), 19, "1 2 3 90 0 0 0 0");
  const std::string e2 = expect_error(short_frame, "bad2.bvh");
  EXPECT_NE(e2.find("bad2.bvh:20:"), std::string::npos) << e2;
  EXPECT_NE(e2.find("8 values"), std::string::npos) << e2;

  std::string truncated = kTwoJointBvh;
  truncated.resize(truncated.find("1 2 3 90"));
  EXPECT_NE(expect_error(truncated, "bad3.bvh").find("bad3.bvh"), std::string::npos);

  std::string bad_channel = kTwoJointBvh;
  bad_channel.replace(bad_channel.find("Xrotation Yrotation Zrotation"), 9, "Wrotation");
  EXPECT_NE(expect_error(bad_channel, "bad4.bvh").find("bad4.bvh:9: unknown channel"),
            std::string::npos);

  EXPECT_NE(expect_error("HIERARCHY\nROOT A\n{\n", "bad5.bvh").find("bad5.bvh:3:"),
            std::string::npos);
  EXPECT_THROW(read_bvh("/nonexistent/x.bvh"), MotionError);
}

TEST(Resample, SlerpsToTheTargetRateAndSpeed) {
  const SourceMotion m = parse_bvh(kTwoJointBvh, "two.bvh");  // 2 frames, 0.5 s apart
  const SourceMotion r = resample(m, 4.0);                    // 0.25 s steps
  ASSERT_EQ(r.num_frames(), 3u);
  const Eigen::Quaterniond mid = r.rotations[1][0];
  EXPECT_NEAR(Eigen::AngleAxisd(mid).angle(), M_PI / 4, 1e-9);
  const SourceMotion fast = resample(m, 4.0, 2.0);  // twice as fast: 0.25 s in all
  EXPECT_EQ(fast.num_frames(), 2u);
}

TEST(DeepMimic, ReadsFramesWithCharacterOffsets) {
  const auto dir = std::filesystem::temp_directory_path() / "ego3dpose_test_deepmimic";
  std::filesystem::create_directories(dir);
  {
    std::ofstream c(dir / "humanoid3d_character.txt");
    c << R"({"Skeleton": {"Joints": [
      {"ID": 0, "Name": "root", "Type": "none", "Parent": -1, "AttachX": 0, "AttachY": 0, "AttachZ": 0},
      {"ID": 1, "Name": "knee", "Type": "revolute", "Parent": 0, "AttachX": 0, "AttachY": -0.5, "AttachZ": 0},
      {"ID": 2, "Name": "foot", "Type": "spherical", "Parent": 1, "AttachX": 0, "AttachY": -0.4, "AttachZ": 0}]}})";
    std::ofstream m(dir / "clip.txt");
    m << R"({"Loop": "none", "Frames": [
      [0.5, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0],
      [0.5, 1, 1, 0, 1, 0, 0, 0, 1.5707963267948966, 1, 0, 0, 0]]})";
    // Frames of varying duration are resampled to the first frame's rate.
    std::ofstream uneven(dir / "uneven.txt");
    uneven << R"({"Frames": [
      [0.5, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0],
      [1.0, 1, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0],
      [0.0, 3, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0]]})";
    std::ofstream bad(dir / "bad.txt");
    bad << R"({"Frames": [[0.5, 0, 1, 0, 1, 0, 0, 0]]})";
  }
  const SourceMotion m = read_deepmimic((dir / "clip.txt").string());
  ASSERT_EQ(m.num_frames(), 2u);
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.5);
  auto g1 = m.global_transforms(1);
  // Knee at (1, 0.5, 0); its 90° turn about z swings the shin (0,-0.4,0) to (0.4, 0, 0).
  EXPECT_NEAR((g1[2].translation() - Eigen::Vector3d(1.4, 0.5, 0)).norm(), 0.0, 1e-9);
  const SourceMotion u = read_deepmimic((dir / "uneven.txt").string());
  ASSERT_EQ(u.num_frames(), 4u);                     // t = 0, 0.5, 1.0, 1.5
  EXPECT_NEAR(u.translations[2][0].x(), 2.0, 1e-9);  // halfway through the 1 s frame
  EXPECT_NEAR(u.translations[3][0].x(), 3.0, 1e-9);
  try {
    read_deepmimic((dir / "bad.txt").string());
    FAIL() << "expected an error";
  } catch (const MotionError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("frame 0"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

double bone_length(const BodyPose& p, int j) {
  return (p.p_world[static_cast<size_t>(j)] - p.p_world[static_cast<size_t>(body_joint_parent(j))])
      .norm();
}

TEST(Procedural, EveryMotionHasConstantBonesAndStandsOnTheGround) {
  for (ProceduralMotion m : all_procedural_motions()) {
    ProceduralOptions options;
    options.lengths = default_bone_lengths(1.6);
    const MotionClip clip = generate_procedural(m, 7, options);
    ASSERT_EQ(clip.frames.size(), 120u);
    EXPECT_FALSE(clip.unrealego_category.empty());
    for (const auto& frame : clip.frames) {
      for (int j = 1; j < kNumBodyJoints; ++j) {
        ASSERT_NEAR(bone_length(frame, j), options.lengths[static_cast<size_t>(j)], 1e-9)
            << procedural_motion_name(m) << " joint " << body_joint_name(j);
      }
      EXPECT_NEAR(ground_margin(frame, options.ground_clearance_m), 0.0, 1e-9);
      double feet = 1e9;
      for (int j : {kFootL, kFootR, kBallL, kBallR}) {
        feet = std::min(feet, frame.p_world[static_cast<size_t>(j)].z());
      }
      EXPECT_GE(feet, options.ground_clearance_m - 1e-9);
      // The head stays above the pelvis in everything we generate.
      EXPECT_GT(frame.p_world[kHead].z(), frame.p_world[kPelvis].z());
    }
  }
}

TEST(Procedural, WalkMovesForwardAndIsDeterministic) {
  const MotionClip a = generate_procedural(ProceduralMotion::kWalk, 3);
  const MotionClip b = generate_procedural(ProceduralMotion::kWalk, 3);
  const MotionClip c = generate_procedural(ProceduralMotion::kWalk, 4);
  EXPECT_GT((a.frames.back().p_world[kPelvis] - a.frames.front().p_world[kPelvis]).head<2>().norm(),
            2.0);
  EXPECT_EQ(a.frames[50].p_world[kHandL], b.frames[50].p_world[kHandL]);
  EXPECT_NE(a.frames[50].p_world[kHandL], c.frames[50].p_world[kHandL]);
  EXPECT_THROW(procedural_motion_from_name("moonwalk"), std::invalid_argument);
}

TEST(Augment, MirrorSwapsSidesAndNoiseKeepsBoneLengths) {
  const MotionClip clip = generate_procedural(ProceduralMotion::kWave, 1);
  const MotionClip m = mirrored(clip);
  const auto& p = clip.frames[40].p_world;
  const auto& q = m.frames[40].p_world;
  EXPECT_NEAR(q[kHandL].y(), -p[kHandR].y(), 1e-12);
  EXPECT_NEAR(q[kHandL].z(), p[kHandR].z(), 1e-12);
  // The head frame stays a right-handed rotation with its left axis mirrored.
  const Eigen::Matrix3d R = m.frames[40].R_world_head.toRotationMatrix();
  EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
  EXPECT_NEAR(R(1, 0), -clip.frames[40].R_world_head.toRotationMatrix()(1, 0), 1e-9);

  std::mt19937_64 rng(5);
  const MotionClip noisy = with_noise(clip, 0.05, rng);
  const BoneLengths longer = default_bone_lengths(1.95);
  const MotionClip tall = with_lengths(noisy, longer);
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    for (int j = 1; j < kNumBodyJoints; ++j) {
      ASSERT_NEAR(bone_length(noisy.frames[f], j), clip.lengths[static_cast<size_t>(j)], 1e-9);
      ASSERT_NEAR(bone_length(tall.frames[f], j), longer[static_cast<size_t>(j)], 1e-9);
    }
  }
  EXPECT_GT((noisy.frames[60].p_world[kHandL] - clip.frames[60].p_world[kHandL]).norm(), 1e-3);
}

Eigen::Vector3d bone(const BodyPose& p, int j) {
  return (p.p_world[static_cast<size_t>(j)] - p.p_world[static_cast<size_t>(body_joint_parent(j))])
      .normalized();
}

TEST(Augment, LimbsOfARotatedCopyGiveTheClipBack) {
  // The donor is the clip itself, turned and moved: expressed in the pelvis and chest axes its
  // limbs are the clip's own, so nothing may change.
  const MotionClip clip = generate_procedural(ProceduralMotion::kWalk, 2);
  const MotionClip turned = transformed(clip, 1.3, Eigen::Vector3d(2.0, -1.0, 0.0));
  for (Limbs limbs : {Limbs::kLegs, Limbs::kArms, Limbs::kLeftArm, Limbs::kRightArm}) {
    const MotionClip same = with_limbs_of(clip, turned, limbs);
    for (size_t f = 0; f < clip.frames.size(); f += 7) {
      for (int j = 0; j < kNumBodyJoints; ++j) {
        const auto i = static_cast<size_t>(j);
        ASSERT_LT((same.frames[f].p_world[i] - clip.frames[f].p_world[i]).norm(), 1e-9)
            << body_joint_name(j) << " frame " << f;
      }
    }
  }
}

TEST(Augment, LimbsOfAnotherClipKeepTheirJointAnglesAndTheClipsBody) {
  const MotionClip clip = generate_procedural(ProceduralMotion::kWave, 1);
  MotionClip donor = generate_procedural(ProceduralMotion::kSquat, 4);
  donor = transformed(donor, 0.7, Eigen::Vector3d::Zero());
  const MotionClip legs = with_limbs_of(clip, donor, Limbs::kLegs);
  const MotionClip left_arm = with_limbs_of(clip, donor, Limbs::kLeftArm);
  for (size_t f = 0; f < clip.frames.size(); f += 5) {
    const BodyPose& c = clip.frames[f];
    const BodyPose& d = donor.frames[std::min(f, donor.frames.size() - 1)];
    const BodyPose& l = legs.frames[f];
    const BodyPose& a = left_arm.frames[f];
    for (int j = 1; j < kNumBodyJoints; ++j) {
      const auto i = static_cast<size_t>(j);
      ASSERT_NEAR(bone_length(l, j), clip.lengths[i], 1e-9);
      ASSERT_NEAR(bone_length(a, j), clip.lengths[i], 1e-9);
    }
    // The knee's and elbow's bend are the donor's.
    EXPECT_NEAR(bone(l, kCalfL).dot(bone(l, kFootL)), bone(d, kCalfL).dot(bone(d, kFootL)), 1e-9);
    EXPECT_NEAR(bone(l, kCalfR).dot(bone(l, kFootR)), bone(d, kCalfR).dot(bone(d, kFootR)), 1e-9);
    EXPECT_NEAR(bone(a, kLowerarmL).dot(bone(a, kHandL)), bone(d, kLowerarmL).dot(bone(d, kHandL)),
                1e-9);
    // Everything else is the clip's: the upper body with the legs swapped, the right arm and the
    // legs with the left arm swapped.
    for (int j : {kSpine, kNeck, kHead, kUpperarmL, kUpperarmR, kHandL, kHandR, kThighL, kThighR}) {
      ASSERT_LT((l.p_world[static_cast<size_t>(j)] - c.p_world[static_cast<size_t>(j)]).norm(),
                1e-9);
    }
    for (int j : {kHandR, kLowerarmR, kUpperarmL, kBallL, kBallR}) {
      ASSERT_LT((a.p_world[static_cast<size_t>(j)] - c.p_world[static_cast<size_t>(j)]).norm(),
                1e-9);
    }
  }
  EXPECT_GT((legs.frames[60].p_world[kBallL] - clip.frames[60].p_world[kBallL]).norm(), 0.05);
  EXPECT_GT((left_arm.frames[60].p_world[kHandL] - clip.frames[60].p_world[kHandL]).norm(), 0.05);
}

TEST(Augment, AHeadTurnRotatesTheHeadAboutTheNeckOnly) {
  const MotionClip clip = generate_procedural(ProceduralMotion::kWalk, 5);
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 0.3, 1).normalized()));
  const MotionClip turned = with_head_turned(clip, turn);
  for (size_t f = 0; f < clip.frames.size(); f += 9) {
    const BodyPose& c = clip.frames[f];
    const BodyPose& t = turned.frames[f];
    for (int j = 0; j < kNumBodyJoints; ++j) {
      if (j == kHead) continue;
      ASSERT_EQ(t.p_world[static_cast<size_t>(j)], c.p_world[static_cast<size_t>(j)]);
    }
    EXPECT_NEAR(bone_length(t, kHead), clip.lengths[kHead], 1e-9);
    EXPECT_LT(t.R_world_head.angularDistance(c.R_world_head * turn), 1e-9);
    // Seen from the head, the neck has not moved (head and neck turn as one), while the world sees
    // the head's offset from the neck turned.
    const Eigen::Vector3d before =
        c.R_world_head.conjugate() * (c.p_world[kNeck] - c.p_world[kHead]);
    const Eigen::Vector3d after =
        t.R_world_head.conjugate() * (t.p_world[kNeck] - t.p_world[kHead]);
    EXPECT_LT((after - before).norm(), 1e-9);
    const Eigen::Quaterniond in_world = c.R_world_head * turn * c.R_world_head.conjugate();
    EXPECT_LT(
        (t.p_world[kHead] - t.p_world[kNeck] - in_world * (c.p_world[kHead] - c.p_world[kNeck]))
            .norm(),
        1e-9);
  }
}

// A bone's direction in the chest's axes (x forward, y to the body's left, z up).
Eigen::Vector3d in_chest_axes(const BodyPose& p, int j) {
  const auto at = [&](int k) { return p.p_world[static_cast<size_t>(k)]; };
  const Eigen::Vector3d y = (at(kUpperarmL) - at(kUpperarmR)).normalized();
  const Eigen::Vector3d up = at(kNeck) - at(kSpine);
  const Eigen::Vector3d z = (up - up.dot(y) * y).normalized();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return R.transpose() * bone(p, j);
}

TEST(Augment, RandomArmsReachPosesTheWalkLacksAndLeaveTheRestOfTheBody) {
  const MotionClip clip = generate_procedural(ProceduralMotion::kWalk, 3);
  int frames = 0, hand_above_neck = 0, walk_hand_above_neck = 0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    std::mt19937_64 rng(seed);
    const MotionClip arm = with_random_arms(clip, Limbs::kLeftArm, rng);
    ASSERT_EQ(arm.frames.size(), clip.frames.size());
    for (size_t f = 0; f < clip.frames.size(); ++f) {
      const BodyPose& c = clip.frames[f];
      const BodyPose& a = arm.frames[f];
      for (int j = 1; j < kNumBodyJoints; ++j)
        ASSERT_NEAR(bone_length(a, j), clip.lengths[static_cast<size_t>(j)], 1e-9);
      for (int j = 0; j < kNumBodyJoints; ++j) {
        if (j == kLowerarmL || j == kHandL) continue;
        ASSERT_LT((a.p_world[static_cast<size_t>(j)] - c.p_world[static_cast<size_t>(j)]).norm(),
                  1e-9)
            << body_joint_name(j) << " frame " << f;
      }
      // Never far behind the back, and across the body only in front of it.
      const Eigen::Vector3d upper = in_chest_axes(a, kLowerarmL);
      ASSERT_GT(upper.x(), -0.5 - 1e-9) << "seed " << seed << " frame " << f;
      ASSERT_FALSE(upper.y() < -1e-9 && upper.x() < -1e-9) << "seed " << seed << " frame " << f;
      // Smooth: the hand does not jump between frames (30 fps).
      if (f > 0) {
        const BodyPose& before = arm.frames[f - 1];
        const Eigen::Vector3d moved = (a.p_world[kHandL] - a.p_world[kNeck]) -
                                      (before.p_world[kHandL] - before.p_world[kNeck]);
        ASSERT_LT(moved.norm(), 0.3) << "seed " << seed << " frame " << f;
      }
      ++frames;
      hand_above_neck += a.p_world[kHandL].z() > a.p_world[kNeck].z() ? 1 : 0;
      walk_hand_above_neck += c.p_world[kHandL].z() > c.p_world[kNeck].z() ? 1 : 0;
    }
  }
  EXPECT_EQ(walk_hand_above_neck, 0);
  EXPECT_GT(hand_above_neck, frames / 10);

  // Reproducible from the seed; both arms when asked; never the legs.
  std::mt19937_64 a(4), b(4);
  const MotionClip both = with_random_arms(clip, Limbs::kArms, a);
  const MotionClip again = with_random_arms(clip, Limbs::kArms, b);
  for (size_t f = 0; f < clip.frames.size(); f += 11) {
    EXPECT_EQ(both.frames[f].p_world[kHandR], again.frames[f].p_world[kHandR]);
  }
  double right_moved = 0.0;
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    right_moved = std::max(
        right_moved, (both.frames[f].p_world[kHandR] - clip.frames[f].p_world[kHandR]).norm());
    const Eigen::Vector3d upper = in_chest_axes(both.frames[f], kLowerarmR);
    ASSERT_FALSE(upper.y() > 1e-9 && upper.x() < -1e-9) << "the right arm crossed behind";
  }
  EXPECT_GT(right_moved, 0.1);
  std::mt19937_64 c(1);
  EXPECT_THROW(with_random_arms(clip, Limbs::kLegs, c), std::invalid_argument);
}

TEST(Category, KeywordsMapToUnrealEgoIds) {
  EXPECT_EQ(unrealego_category_for("playground - forward jumps, turn around"), "001");
  EXPECT_EQ(unrealego_category_for("walk backwards"), "021");
  EXPECT_EQ(unrealego_category_for("Boxing"), "024");
  EXPECT_EQ(unrealego_category_for("humanoid3d_walk"), "020");
  EXPECT_EQ(unrealego_category_for("xyz"), "");
}

}  // namespace
}  // namespace ego3dpose::sim
