#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include <ego3dpose/core/keypoints.hpp>

#include "../support/temp_dir.hpp"

namespace ego3dpose {
namespace {

constexpr size_t kHeatmaps = 3;

KeypointSample make_sample(float offset, JointViewState state) {
  KeypointSample s;
  for (size_t v = 0; v < 2; ++v) {
    for (size_t k = 0; k < kHeatmaps; ++k) {
      const float u = 100.0F + 10.0F * static_cast<float>(k);
      const float w = 120.0F + static_cast<float>(v);
      s.gt_uv[v].insert(s.gt_uv[v].end(), {u, w});
      s.uv[v].insert(s.uv[v].end(), {u + offset, w - offset});
      s.confidence[v].push_back(0.5F + 0.1F * static_cast<float>(k));
      s.gt_state[v].push_back(state);
    }
  }
  s.pose_local_m = {0.1F, 0.2F, 0.3F, -0.1F, -0.2F, -0.3F};
  s.limb_directions = {1.0F, 0.0F, 0.0F};
  s.category = "020";
  s.id = "seq/frame_" + std::to_string(offset);
  return s;
}

TEST(KeypointFile, RoundTripsEverySample) {
  test::TempDir dir;
  const std::string path = dir.file("k.kpt");
  std::vector<KeypointSample> samples = {make_sample(1.5F, JointViewState::kVisible),
                                         make_sample(-2.0F, JointViewState::kOccluded)};
  samples[1].gt_state[1][2] = JointViewState::kOutOfView;
  write_keypoint_file(path, samples, 256);
  int size = 0;
  bool mirror_averaged = true;
  const KeypointSet read = read_keypoint_file(path, &size, &mirror_averaged);
  EXPECT_EQ(size, 256);
  EXPECT_FALSE(mirror_averaged);
  // How stage 1 read them travels in the header.
  write_keypoint_file(dir.file("m.kpt"), samples, 256, /*mirror_averaged=*/true);
  (void)read_keypoint_file(dir.file("m.kpt"), nullptr, &mirror_averaged);
  EXPECT_TRUE(mirror_averaged);
  ASSERT_EQ(read.size(), 2U);
  for (size_t i = 0; i < 2; ++i) {
    const KeypointSample& a = samples[i];
    const KeypointSample& b = read.at(i);
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.category, b.category);
    EXPECT_EQ(a.uv, b.uv);
    EXPECT_EQ(a.confidence, b.confidence);
    EXPECT_EQ(a.gt_uv, b.gt_uv);
    EXPECT_EQ(a.gt_state, b.gt_state);
    EXPECT_EQ(a.pose_local_m, b.pose_local_m);
    EXPECT_EQ(a.limb_directions, b.limb_directions);
  }
}

TEST(KeypointFile, KeepsDownWhereASampleHasItAndReadsOlderFilesWithout) {
  test::TempDir dir;
  std::vector<KeypointSample> samples = {make_sample(1.5F, JointViewState::kVisible),
                                         make_sample(-2.0F, JointViewState::kOccluded),
                                         make_sample(0.5F, JointViewState::kVisible)};
  samples[0].down_left = {0.0F, 0.6F, 0.8F};
  samples[2].down_left = {0.0F, 1.0F, 0.0F};
  write_keypoint_file(dir.file("d.kpt"), samples, 256);
  const KeypointSet read = read_keypoint_file(dir.file("d.kpt"));
  ASSERT_EQ(read.size(), 3U);
  EXPECT_EQ(read.at(0).down_left, samples[0].down_left);
  EXPECT_TRUE(read.at(1).down_left.empty());  // unknown stays unknown
  EXPECT_EQ(read.at(2).down_left, samples[2].down_left);
  EXPECT_EQ(read.at(2).pose_local_m, samples[2].pose_local_m);
  // Without any down the file is as before, and reads back without.
  samples[0].down_left.clear();
  samples[2].down_left.clear();
  write_keypoint_file(dir.file("plain.kpt"), samples, 256);
  const KeypointSet plain = read_keypoint_file(dir.file("plain.kpt"));
  for (const KeypointSample& s : plain.samples())
    EXPECT_TRUE(s.down_left.empty());
  EXPECT_LT(std::filesystem::file_size(dir.file("plain.kpt")),
            std::filesystem::file_size(dir.file("d.kpt")));
  // A down that is not unit length is a broken file.
  samples[0].down_left = {0.0F, 2.0F, 0.0F};
  write_keypoint_file(dir.file("bad.kpt"), samples, 256);
  try {
    (void)read_keypoint_file(dir.file("bad.kpt"));
    FAIL() << "a down of length 2 accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.file("bad.kpt")), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not unit"), std::string::npos) << e.what();
  }
}

TEST(KeypointFile, ATruncatedOrForeignFileIsAnErrorNamingIt) {
  test::TempDir dir;
  const std::string path = dir.file("k.kpt");
  write_keypoint_file(path, {make_sample(1.0F, JointViewState::kVisible)}, 256);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 8);
  try {
    (void)read_keypoint_file(path);
    FAIL() << "a truncated file was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "not a keypoint file\n";
  EXPECT_THROW((void)read_keypoint_file(path), std::runtime_error);
}

TEST(KeypointFile, SamplesOfDifferentSizesAreRefused) {
  test::TempDir dir;
  std::vector<KeypointSample> samples = {make_sample(1.0F, JointViewState::kVisible),
                                         make_sample(1.0F, JointViewState::kVisible)};
  samples[1].pose_local_m.pop_back();
  EXPECT_THROW(write_keypoint_file(dir.file("k.kpt"), samples, 256), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir.file("k.kpt")));
}

TEST(KeypointErrorModel, DrawsMeasuredErrorsWithTheirConfidence) {
  // Visible joints were measured 1.5 px off with confidence 0.5 + 0.1 k; occluded ones 4 px.
  std::vector<KeypointSample> measured;
  for (int i = 0; i < 20; ++i) {
    measured.push_back(make_sample(1.5F, JointViewState::kVisible));
    measured.push_back(make_sample(4.0F, JointViewState::kOccluded));
  }
  const KeypointSet set(measured);
  const KeypointErrorModel model = KeypointErrorModel::fit(set, 256);
  EXPECT_NEAR(model.median_error_px(JointViewState::kVisible), 1.5 * std::sqrt(2.0), 1e-4);
  EXPECT_NEAR(model.median_error_px(JointViewState::kOccluded), 4.0 * std::sqrt(2.0), 1e-4);

  KeypointSample clean = make_sample(0.0F, JointViewState::kVisible);
  clean.gt_state[1][1] = JointViewState::kOccluded;
  std::mt19937_64 rng(3);
  model.simulate(clean, rng);
  EXPECT_FLOAT_EQ(clean.uv[0][0] - clean.gt_uv[0][0], 1.5F);
  EXPECT_FLOAT_EQ(clean.uv[0][1] - clean.gt_uv[0][1], -1.5F);
  EXPECT_FLOAT_EQ(clean.uv[1][2] - clean.gt_uv[1][2], 4.0F);  // joint 1 of the right view
  EXPECT_FLOAT_EQ(clean.confidence[0][2], 0.7F);
}

TEST(KeypointErrorModel, BothViewsErrorsComeFromTheSameMeasuredFrame) {
  // 25 frames, each with its own error, the same in both views (a joint mistaken for the same
  // wrong point by both cameras). Independent draws per view would almost never agree.
  std::vector<KeypointSample> measured;
  for (int i = 0; i < 25; ++i)
    measured.push_back(make_sample(0.5F * static_cast<float>(i), JointViewState::kVisible));
  const KeypointErrorModel model = KeypointErrorModel::fit(KeypointSet(measured), 256);
  std::mt19937_64 rng(7);
  std::set<float> seen;
  for (int trial = 0; trial < 50; ++trial) {
    KeypointSample clean = make_sample(0.0F, JointViewState::kVisible);
    model.simulate(clean, rng);
    for (size_t k = 0; k < kHeatmaps; ++k) {
      const float left = clean.uv[0][2 * k] - clean.gt_uv[0][2 * k];
      EXPECT_FLOAT_EQ(clean.uv[1][2 * k] - clean.gt_uv[1][2 * k], left);
      seen.insert(left);
    }
  }
  EXPECT_GT(seen.size(), 10U);  // and still drawn from many frames
}

TEST(KeypointErrorModel, OutOfViewJointsTakeAMeasuredPixelInsideTheImage) {
  std::vector<KeypointSample> measured;
  for (int i = 0; i < 5; ++i) {
    KeypointSample s = make_sample(0.0F, JointViewState::kOutOfView);
    for (auto& view : s.uv)
      for (size_t k = 0; k < view.size(); k += 2)
        view[k] = 30.0F;  // stage 1 put the out-of-view joint at u = 30
    measured.push_back(s);
  }
  // Without any in-view joint there is nothing to simulate one from.
  EXPECT_THROW((void)KeypointErrorModel::fit(KeypointSet(measured), 256), std::invalid_argument);
  {
    // Nor can a model that never saw a joint out of view simulate one.
    const KeypointErrorModel in_view_only =
        KeypointErrorModel::fit(KeypointSet({make_sample(1.0F, JointViewState::kVisible)}), 256);
    KeypointSample out = make_sample(0.0F, JointViewState::kOutOfView);
    std::mt19937_64 rng(2);
    EXPECT_THROW(in_view_only.simulate(out, rng), std::invalid_argument);
  }
  measured.push_back(make_sample(1.0F, JointViewState::kVisible));
  const KeypointErrorModel model = KeypointErrorModel::fit(KeypointSet(measured), 256);
  KeypointSample clean = make_sample(0.0F, JointViewState::kOutOfView);
  clean.gt_uv[0][0] = -500.0F;  // far outside the image
  std::mt19937_64 rng(1);
  model.simulate(clean, rng);
  EXPECT_FLOAT_EQ(clean.uv[0][0], 30.0F);
  // Occluded joints were never measured: they borrow the visible ones' errors.
  clean = make_sample(0.0F, JointViewState::kOccluded);
  clean.gt_uv[0][0] = 255.5F;  // at the border: kept inside the image
  model.simulate(clean, rng);
  EXPECT_FLOAT_EQ(clean.uv[0][2] - clean.gt_uv[0][2], 1.0F);
  EXPECT_FLOAT_EQ(clean.uv[0][0], 255.0F);
}

TEST(KeypointErrorModel, ChoosingFramesByPoseCopiesTheErrorsOfTheNearestPoses) {
  // Two kinds of measured frames: standing poses whose joints stage 1 put 2 px right, raised
  // poses it put 6 px left. Errors of a raised pose come from raised poses only.
  std::vector<KeypointSample> measured;
  for (int i = 0; i < 30; ++i) {
    KeypointSample standing = make_sample(2.0F, JointViewState::kVisible);
    KeypointSample raised = make_sample(-6.0F, JointViewState::kVisible);
    for (float& x : raised.pose_local_m)
      x += 0.5F + 0.01F * static_cast<float>(i);
    for (float& x : standing.pose_local_m)
      x -= 0.01F * static_cast<float>(i);
    measured.push_back(standing);
    measured.push_back(raised);
  }
  const KeypointSet set(measured);
  const KeypointErrorModel by_pose = KeypointErrorModel::fit(set, 256, /*neighbours=*/10);
  const KeypointErrorModel any_frame = KeypointErrorModel::fit(set, 256);
  EXPECT_EQ(by_pose.neighbours(), 10);
  std::mt19937_64 rng(5);
  std::vector<KeypointSample> batch;
  for (int i = 0; i < 40; ++i) {
    KeypointSample s = make_sample(0.0F, JointViewState::kVisible);
    if (i % 2 == 1) {
      for (float& x : s.pose_local_m)
        x += 0.6F;
    }
    batch.push_back(s);
  }
  std::vector<KeypointSample> unmatched = batch;
  by_pose.simulate(batch, rng);
  any_frame.simulate(unmatched, rng);
  int mismatched_by_any_frame = 0;
  for (size_t i = 0; i < batch.size(); ++i) {
    const float expected = i % 2 == 1 ? -6.0F : 2.0F;
    EXPECT_FLOAT_EQ(batch[i].uv[0][0] - batch[i].gt_uv[0][0], expected) << "sample " << i;
    EXPECT_FLOAT_EQ(batch[i].uv[1][4] - batch[i].gt_uv[1][4], expected) << "sample " << i;
    if (unmatched[i].uv[0][0] - unmatched[i].gt_uv[0][0] != expected) ++mismatched_by_any_frame;
  }
  EXPECT_GT(mismatched_by_any_frame, 5);  // without the pose, half the errors are the other kind
  // One sample at a time chooses the same way.
  KeypointSample one = make_sample(0.0F, JointViewState::kVisible);
  by_pose.simulate(one, rng);
  EXPECT_FLOAT_EQ(one.uv[0][0] - one.gt_uv[0][0], 2.0F);
}

TEST(KeypointErrorModel, ChoosingFramesByPoseNeedsPosesOfOneSize) {
  std::vector<KeypointSample> measured(25, make_sample(1.0F, JointViewState::kVisible));
  measured[3].pose_local_m.pop_back();
  EXPECT_THROW((void)KeypointErrorModel::fit(KeypointSet(measured), 256, 4), std::invalid_argument);
  EXPECT_NO_THROW((void)KeypointErrorModel::fit(KeypointSet(measured), 256));  // poses unused
  EXPECT_THROW((void)KeypointErrorModel::fit(KeypointSet(measured), 256, -1),
               std::invalid_argument);
  measured[3] = make_sample(1.0F, JointViewState::kVisible);
  const KeypointErrorModel model = KeypointErrorModel::fit(KeypointSet(measured), 256, 4);
  KeypointSample short_pose = make_sample(0.0F, JointViewState::kVisible);
  short_pose.pose_local_m.resize(3);
  std::mt19937_64 rng(1);
  try {
    model.simulate(short_pose, rng);
    FAIL() << "a pose of another size was matched";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(short_pose.id), std::string::npos) << e.what();
  }
}

TEST(KeypointSequences, FramesFollowEachOtherWithinTheirSequenceOnly) {
  EXPECT_TRUE(is_next_frame("a/s/frame_1", "a/s/frame_2"));
  EXPECT_TRUE(is_next_frame("a/s/frame_9", "a/s/frame_10"));
  EXPECT_FALSE(is_next_frame("a/s/frame_2", "a/s/frame_1"));  // backwards
  EXPECT_FALSE(is_next_frame("a/s/frame_1", "a/s/frame_3"));  // a gap
  EXPECT_FALSE(is_next_frame("a/s/frame_1", "a/t/frame_2"));  // another sequence
  EXPECT_FALSE(is_next_frame("a/s/frame_x", "a/s/frame_1"));
  EXPECT_FALSE(is_next_frame("", "a/s/frame_0"));
  EXPECT_FALSE(is_next_frame("a/s/frame_1", "a/s/frame_2b"));
}

TEST(KeypointSequences, WindowsHoldEachFramesPredecessorsAndRepeatASequencesFirstFrame) {
  std::vector<KeypointSample> samples;
  for (const char* id :
       {"a/frame_0", "a/frame_1", "a/frame_2", "b/frame_0", "b/frame_1", "c/frame_5"}) {
    samples.push_back(make_sample(0.0F, JointViewState::kVisible));
    samples.back().id = id;
  }
  const KeypointSet set(samples);
  EXPECT_EQ(history_windows(set, 2), (std::vector<size_t>{0, 0, 0, 1, 0, 0, 2, 1, 0,  //
                                                          3, 3, 3, 4, 3, 3, 5, 5, 5}));
  EXPECT_EQ(history_windows(set, 0), (std::vector<size_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_THROW(history_windows(set, -1), std::invalid_argument);
}

TEST(KeypointErrorModel, AWindowCopiesTheErrorsOfConsecutiveMeasuredFrames) {
  // Measured frame i of one sequence is 0.5·i px off: a window's errors must be those of
  // frames m, m − 1, m − 2 (stage 1's errors persist from frame to frame), the first frame
  // standing in for those before it.
  std::vector<KeypointSample> measured;
  for (int i = 0; i < 30; ++i) {
    measured.push_back(make_sample(0.5F * static_cast<float>(i), JointViewState::kVisible));
    measured.back().id = "m/frame_" + std::to_string(i);
  }
  const KeypointErrorModel model = KeypointErrorModel::fit(KeypointSet(measured), 256);
  std::mt19937_64 rng(11);
  std::set<float> currents;
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<KeypointSample> window(3, make_sample(0.0F, JointViewState::kVisible));
    model.simulate_windows(window, 3, rng);
    const float current = window[0].uv[0][0] - window[0].gt_uv[0][0];
    currents.insert(current);
    for (size_t k = 1; k < 3; ++k) {
      const float expected = std::max(0.0F, current - 0.5F * static_cast<float>(k));
      EXPECT_FLOAT_EQ(window[k].uv[0][0] - window[k].gt_uv[0][0], expected) << "frame " << k;
      EXPECT_FLOAT_EQ(window[k].uv[1][4] - window[k].gt_uv[1][4], expected) << "frame " << k;
    }
  }
  EXPECT_GT(currents.size(), 10U);  // windows start at many measured frames
  std::vector<KeypointSample> ragged(4, make_sample(0.0F, JointViewState::kVisible));
  EXPECT_THROW(model.simulate_windows(ragged, 3, rng), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
