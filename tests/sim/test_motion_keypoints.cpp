#include <cmath>

#include <gtest/gtest.h>

#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>

namespace ego3dpose::sim {
namespace {

std::unique_ptr<CameraModel> input_camera(const CameraModel& c) {
  return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, 64, false),
                                   preproc::PreprocConfig{})
      .output_camera(c);
}

struct Fixture {
  StereoRig rig = load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
  SynthConfig config = [] {
    SynthConfig c;
    c.motion_paths.clear();  // procedural motion: no files needed
    c.frames_per_sequence = 6;
    c.baseline_m = 0.12;  // the generator's rig, not the file's, must be used
    return c;
  }();
  SynthGenerator generator{config, rig, input_camera(*rig.left), input_camera(*rig.right), 11};
  MotionKeypointStream stream(Split split, int first = 0, PoseAugmentation augmentation = {}) {
    return MotionKeypointStream(generator, {input_camera(*rig.left), input_camera(*rig.right)},
                                split, first, 1, augmentation);
  }
};

TEST(MotionKeypoints, EqualTheRenderersGroundTruthForTheSameFrames) {
  Fixture f;
  MotionKeypointStream stream = f.stream(Split::kTrain);
  const Sequence seq = f.generator.make_sequence(3);
  const std::vector<KeypointSample> samples = stream.samples_of(seq);
  ASSERT_EQ(samples.size(), seq.frame_indices.size());
  int visible = 0, hidden = 0;
  for (size_t frame = 0; frame < samples.size(); ++frame) {
    const RenderedFrame rendered = f.generator.render_frame(seq, frame, false, false);
    const KeypointSample want = keypoint_sample_from_ground_truth(rendered.views);
    const KeypointSample& got = samples[frame];
    EXPECT_EQ(got.gt_uv, want.gt_uv);
    EXPECT_EQ(got.gt_state, want.gt_state);
    EXPECT_EQ(got.pose_local_m, want.pose_local_m);
    EXPECT_EQ(got.limb_directions, want.limb_directions);
    EXPECT_TRUE(got.uv[0].empty());  // stage-1-like 2D is the error model's job
    for (const auto& view : got.gt_state)
      for (JointViewState s : view)
        (s == JointViewState::kVisible ? visible : hidden)++;
    // The pose is pelvis-relative in the left camera's frame.
    const Eigen::Vector3d head =
        rendered.views[0].p_joint_in_cam[0] - rendered.views[0].p_pelvis_in_cam;
    EXPECT_NEAR(got.pose_local_m[0], head.x(), 1e-6);
    EXPECT_NEAR(got.pose_local_m[2], head.z(), 1e-6);
    // Down in the left camera's frame is the world's −z there.
    ASSERT_EQ(got.down_left.size(), 3U);
    const Eigen::Vector3d down =
        rendered.views[0].T_world_from_cam.rotation().transpose() * Eigen::Vector3d(0.0, 0.0, -1.0);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(got.down_left[static_cast<size_t>(k)], down[k], 1e-6);
  }
  EXPECT_GT(visible, 0);
  EXPECT_GT(hidden, 0);
}

// The lifter's height input comes from the leg bones (core/gravity.hpp stature_from_pose); for
// the simulator's subjects it tracks their height within their proportions' spread.
TEST(MotionKeypoints, TheLegBonesTellTheSubjectsHeight) {
  Fixture f;
  MotionKeypointStream stream = f.stream(Split::kTrain);
  double relative_error = 0.0;
  double shortest = 10.0, tallest = 0.0, stature_of_shortest = 0.0, stature_of_tallest = 0.0;
  constexpr int kSequences = 30;
  for (int i = 0; i < kSequences; ++i) {
    const Sequence seq = f.generator.make_sequence(i);
    const std::vector<KeypointSample> samples = stream.samples_of(seq);
    const double first = stature_from_pose(samples.front().pose_local_m);
    EXPECT_NEAR(stature_from_pose(samples.back().pose_local_m), first, 1e-4);  // any pose
    relative_error += std::abs(first / seq.subject.height_m - 1.0);
    if (seq.subject.height_m < shortest) {
      shortest = seq.subject.height_m;
      stature_of_shortest = first;
    }
    if (seq.subject.height_m > tallest) {
      tallest = seq.subject.height_m;
      stature_of_tallest = first;
    }
  }
  EXPECT_LT(relative_error / kSequences, 0.05);
  ASSERT_GT(tallest - shortest, 0.2);
  EXPECT_GT(stature_of_tallest, stature_of_shortest + 0.1);
}

TEST(MotionKeypoints, TheStreamKeepsToItsSplit) {
  Fixture f;
  MotionKeypointStream stream = f.stream(Split::kValidation, 500);
  for (int i = 0; i < 3; ++i) {
    const std::vector<KeypointSample> samples = stream.next_sequence();
    ASSERT_EQ(samples.size(), 6U);
    // ids carry the sequence's folder, whose last part ends in its index.
    const std::string& id = samples.front().id;
    const auto underscore = id.rfind('_', id.rfind("/frame_") - 1);
    const int index = std::stoi(id.substr(underscore + 1, 5));
    EXPECT_GE(index, 500);
    EXPECT_EQ(f.generator.sequence_split(index), Split::kValidation) << id;
  }
}

TEST(MotionKeypoints, PoseAugmentationIsReproducibleAndKeepsTheSubjectsBones) {
  Fixture f;
  PoseAugmentation augmentation;
  augmentation.limb_swap = 1.0;
  augmentation.bone_noise_rad = 0.1;
  MotionKeypointStream plain = f.stream(Split::kTrain, 40);
  MotionKeypointStream a = f.stream(Split::kTrain, 40, augmentation);
  MotionKeypointStream b = f.stream(Split::kTrain, 40, augmentation);
  for (int i = 0; i < 4; ++i) {
    const std::vector<KeypointSample> p = plain.next_sequence();
    const std::vector<KeypointSample> x = a.next_sequence();
    const std::vector<KeypointSample> y = b.next_sequence();
    ASSERT_EQ(x.size(), p.size());
    EXPECT_EQ(x.front().id, p.front().id);  // the same sequences, other poses
    EXPECT_NE(x.front().pose_local_m, p.front().pose_local_m);
    for (size_t k = 0; k < x.size(); ++k) {
      EXPECT_EQ(x[k].pose_local_m, y[k].pose_local_m);
      EXPECT_EQ(x[k].gt_uv, y[k].gt_uv);
    }
  }
  // Same subject and plan: the augmented sequence's bones have the plain one's lengths.
  const Sequence seq = f.generator.make_sequence(41);
  const Sequence aug = a.augmented_sequence(41);
  for (size_t frame : seq.frame_indices) {
    for (int j = 1; j < kNumBodyJoints; ++j) {
      const auto i = static_cast<size_t>(j);
      const auto parent = static_cast<size_t>(body_joint_parent(j));
      EXPECT_NEAR(
          (aug.clip.frames[frame].p_world[i] - aug.clip.frames[frame].p_world[parent]).norm(),
          seq.clip.lengths[i], 1e-9);
    }
  }
  augmentation.limb_swap = 1.5;
  EXPECT_THROW(f.stream(Split::kTrain, 0, augmentation), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::sim
