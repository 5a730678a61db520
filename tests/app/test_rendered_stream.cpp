// Stage 1's never-repeating rendered stream (app/rendered_stream.hpp): a streamed frame is the
// sample that `synth` writes and the dataset loader reads back; every sample is a frame of its
// own training sequence; `ego3dpose train` trains stage 1 on it (data.stream) and refuses a
// stream whose cameras are not those of the dataset that validates.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <set>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>

#include "commands.hpp"
#include "rendered_stream.hpp"
#include "support/cli.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

constexpr uint64_t kSeed = 5;
constexpr const char* kSynthConfig =
    "rig: " EGO3DPOSE_SOURCE_DIR
    "/config/rigs/glasses-kb-1024.yaml\n"
    "image_mode: direct256\nmotion_paths: []\nprocedural: true\n"
    "frames_per_sequence: 3\nframe_stride: 2\nsubjects: 6\nthreads: 2\n";

// Sequences 0..15 (3 frames each) rendered once for the whole test program: the stream's first
// two samples come from them when it starts at sequence 0.
const test::TempDir& dataset_dir() {
  static const test::TempDir dir;
  static const bool rendered = [] {
    test::run_subcommand(add_synth_command,
                         {"synth", "--config", dir.write("synth.yaml", kSynthConfig), "--out",
                          dir.file("data"), "--frames", "48", "--seed", std::to_string(kSeed)});
    return true;
  }();
  (void)rendered;
  return dir;
}

// The stream of the test's synth config and seed, from sequence `first` on.
RenderedStreamOptions stream_options(int first) {
  RenderedStreamOptions options;
  options.synth_config = dataset_dir().file("synth.yaml");
  options.seed = kSeed;
  options.first_sequence = first;
  return options;
}

data::SourceOptions subpixel_options() {
  data::SourceOptions options;
  options.subpixel_joint_targets = true;
  return options;
}

void expect_near(const std::vector<float>& got, const std::vector<float>& want, float tolerance,
                 const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  float worst = 0.0F;
  for (size_t k = 0; k < got.size(); ++k)
    worst = std::max(worst, std::abs(got[k] - want[k]));
  EXPECT_LE(worst, tolerance) << what;
}

TEST(RenderedStream, AStreamedFrameIsTheSampleSynthWritesAndTheLoaderReads) {
  const test::TempDir& dir = dataset_dir();
  const RenderedStreamSource stream(stream_options(0), subpixel_options());
  const auto written = data::DatasetSource::open(dir.file("data"), "train", subpixel_options());
  for (size_t index : {size_t{0}, size_t{1}}) {
    const auto [sequence, frame] = stream.frame_of(index);
    ASSERT_LT(sequence, 16);
    const std::string suffix = fmt::format("_{:05d}/frame_{}", sequence, frame);
    size_t found = written->size();
    for (size_t i = 0; i < written->size(); ++i) {
      const std::string id = written->frame(i).sequence_dir + "/" + written->frame(i).stem;
      if (id.size() >= suffix.size() &&
          id.compare(id.size() - suffix.size(), suffix.size(), suffix) == 0)
        found = i;
    }
    ASSERT_LT(found, written->size()) << "no written frame ends in " << suffix;
    const StereoSample want = written->load(found);
    const StereoSample got = stream.load(index);
    SCOPED_TRACE(want.id);
    EXPECT_NE(got.id.find(suffix), std::string::npos) << got.id;
    EXPECT_EQ(got.category, want.category);
    for (size_t v = 0; v < 2; ++v) {
      expect_near(got.images[v], want.images[v], 1e-5F, "image");
      expect_near(got.targets[v].joint_heatmaps, want.targets[v].joint_heatmaps, 1e-5F,
                  "joint heatmaps");
      expect_near(got.targets[v].pe_maps, want.targets[v].pe_maps, 1e-5F, "PE maps");
      expect_near(got.joints_2d_px[v], want.joints_2d_px[v], 1e-3F, "2D joints");
      EXPECT_EQ(got.joint_states[v], want.joint_states[v]);
    }
    expect_near(got.pose_local_m, want.pose_local_m, 1e-5F, "pose");
    expect_near(got.limb_directions, want.limb_directions, 1e-5F, "limb directions");
  }
}

TEST(RenderedStream, EverySampleIsAFrameOfItsOwnTrainingSequence) {
  const RenderedStreamSource stream(stream_options(1000), {});
  EXPECT_GT(stream.size(), size_t{100'000'000});
  std::set<int> sequences;
  std::set<size_t> frames;
  for (size_t i = 0; i < 200; ++i) {
    const auto [sequence, frame] = stream.frame_of(i);
    EXPECT_GE(sequence, 1000 + static_cast<int>(i) * RenderedStreamSource::kCandidates);
    EXPECT_LT(sequence, 1000 + static_cast<int>(i + 1) * RenderedStreamSource::kCandidates);
    EXPECT_EQ(stream.generator().sequence_split(sequence), sim::Split::kTrain) << sequence;
    EXPECT_LT(frame, 3U);
    sequences.insert(sequence);
    frames.insert(frame);
  }
  EXPECT_EQ(sequences.size(), 200U);
  EXPECT_EQ(frames.size(), 3U);  // every frame of a sequence gets drawn
}

TEST(RenderedStream, ASampleWithoutATrainingCandidateTakesTheNextTrainingSequence) {
  // About one sample in 50,000 has none of its 8 candidates in the training split; a long
  // streamed run used to stop there.
  const RenderedStreamSource stream(stream_options(1000), {});
  const auto is_train = [&](int sequence) {
    return stream.generator().sequence_split(sequence) == sim::Split::kTrain;
  };
  constexpr int k = RenderedStreamSource::kCandidates;
  size_t index = 0;
  for (;; ++index) {
    ASSERT_LT(index, size_t{2'000'000}) << "no sample without a training candidate";
    const int base = 1000 + static_cast<int>(index) * k;
    bool any = false;
    for (int c = 0; c < k && !any; ++c)
      any = is_train(base + c);
    if (!any) break;
  }
  const int base = 1000 + static_cast<int>(index) * k;
  const auto [sequence, frame] = stream.frame_of(index);
  EXPECT_GE(sequence, base + k);
  EXPECT_TRUE(is_train(sequence)) << sequence;
  for (int s = base + k; s < sequence; ++s)
    EXPECT_FALSE(is_train(s)) << s;  // the first training sequence after the candidates
  EXPECT_LT(frame, 3U);
}

TEST(RenderedStream, HardPoseWeightDrawsTheFramesWithHardJointsMoreOften) {
  // Sequences of 20 frames, so that their frames differ in what the cameras see.
  const test::TempDir dir;
  std::string config = kSynthConfig;
  config.replace(config.find("frames_per_sequence: 3"), 22, "frames_per_sequence: 20");
  RenderedStreamOptions options = stream_options(2000);
  options.synth_config = dir.write("synth20.yaml", config);
  const RenderedStreamSource uniform(options, {});
  options.hard_pose_weight = 10.0;
  const RenderedStreamSource weighted(options, {});
  const sim::MotionKeypointStream truth(weighted.generator(),
                                        {weighted.camera(0).clone(), weighted.camera(1).clone()},
                                        sim::Split::kTrain, 0);
  // Over many samples: the hard joints of the frame drawn, against the sequence's mean.
  double uniform_excess = 0.0, weighted_excess = 0.0;
  size_t varied = 0;
  for (size_t i = 0; i < 150; ++i) {
    const auto [sequence, frame] = weighted.frame_of(i);
    EXPECT_EQ(uniform.frame_of(i).first, sequence);  // the same sequence, another frame choice
    EXPECT_EQ(weighted.frame_of(i), std::make_pair(sequence, frame));  // reproducible
    const std::vector<KeypointSample> frames =
        truth.samples_of(weighted.generator().make_sequence(sequence));
    ASSERT_EQ(frames.size(), 20U);
    ASSERT_LT(frame, frames.size());
    std::vector<int> hard;
    for (const KeypointSample& f : frames)
      hard.push_back(RenderedStreamSource::hard_joints(f));
    const double mean = std::accumulate(hard.begin(), hard.end(), 0.0) / 20.0;
    if (*std::max_element(hard.begin(), hard.end()) != *std::min_element(hard.begin(), hard.end()))
      ++varied;
    weighted_excess += hard[frame] - mean;
    uniform_excess += hard[uniform.frame_of(i).second] - mean;
  }
  ASSERT_GT(varied, 20U) << "too few sequences whose frames differ to test the weighting";
  EXPECT_GT(weighted_excess / 150.0, 0.1);
  EXPECT_LT(std::abs(uniform_excess / 150.0), 0.5 * weighted_excess / 150.0);
  options.hard_pose_weight = -1.0;
  EXPECT_THROW(RenderedStreamSource(options, {}), std::invalid_argument);
}

TEST(RenderedStream, PoseAugmentationRendersArmPosesTheMotionsLack) {
  const RenderedStreamSource plain(stream_options(3000), {});
  RenderedStreamOptions options = stream_options(3000);
  options.pose_augmentation.random_arms = 1.0;
  const RenderedStreamSource augmented(options, {});
  const Skeleton& skeleton = unrealego_skeleton();
  const std::set<int> arm_joints = {skeleton.index_of("lowerarm_l"), skeleton.index_of("hand_l"),
                                    skeleton.index_of("lowerarm_r"), skeleton.index_of("hand_r")};
  double arms_moved = 0.0, image_change = 0.0;
  for (size_t i = 0; i < 6; ++i) {
    ASSERT_EQ(augmented.frame_of(i), plain.frame_of(i));  // the same frame of the same sequence
    const StereoSample a = augmented.load(i);
    const StereoSample p = plain.load(i);
    ASSERT_EQ(a.pose_local_m.size(), 3 * static_cast<size_t>(skeleton.num_joints()));
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      const auto k = static_cast<size_t>(3 * j);
      const double moved = std::hypot(a.pose_local_m[k] - p.pose_local_m[k],
                                      a.pose_local_m[k + 1] - p.pose_local_m[k + 1],
                                      a.pose_local_m[k + 2] - p.pose_local_m[k + 2]);
      if (arm_joints.count(j) > 0) {
        arms_moved = std::max(arms_moved, moved);
      } else {
        EXPECT_LT(moved, 1e-5) << skeleton.joint(j).name << " of sample " << i;
      }
    }
    // The images show the new arms.
    for (size_t v = 0; v < 2; ++v) {
      for (size_t k = 0; k < a.images[v].size(); ++k)
        image_change += static_cast<double>(std::abs(a.images[v][k] - p.images[v][k]));
    }
  }
  EXPECT_GT(arms_moved, 0.1);
  EXPECT_GT(image_change, 0.0);
  options.pose_augmentation.random_arms = 1.5;
  EXPECT_THROW(RenderedStreamSource(options, {}), std::invalid_argument);
}

// A tiny stage 1 at the dataset's 256-px input, two steps on streamed frames.
std::string stream_train_config(const test::TempDir& dir, const std::string& synth_config) {
  return dir.write("stream.yaml",
                   "model:\n"
                   "  preset: lite\n"
                   "  heatmap: {trunk_width: 8, lateral: [8, 8, 12, 16], up: [8, 8, 16]}\n"
                   "train:\n"
                   "  stages: stage1\n"
                   "  batch_size: 2\n"
                   "  threads: 1\n"
                   "  stage1: {niter: 2, niter_decay: 0, auto_restart: false}\n"
                   "data:\n"
                   "  kind: dataset\n"
                   "  stream: {synth_config: " +
                       synth_config + ", seed: 5, samples_per_epoch: 2}\n");
}

std::string train_error(const std::vector<std::string>& argv) {
  try {
    test::run_subcommand(add_train_command, argv);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(RenderedStream, TrainRunsStage1OnItAndRefusesOtherCameras) {
  const test::TempDir& data = dataset_dir();
  test::TempDir dir;
  const std::string config = stream_train_config(dir, data.file("synth.yaml"));
  ASSERT_EQ(train_error({"train", "--config", config, "--data", data.file("data"), "--out",
                         dir.file("run")}),
            "");
  std::ifstream log(dir.path() / "run" / "loss_log.jsonl");
  size_t steps = 0;
  for (std::string line; std::getline(log, line);)
    ++steps;
  EXPECT_EQ(steps, 2U);  // one step per 2-sample epoch, two epochs
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "run" / "stage1.ckpt"));

  // A stream that moves the right camera would train on another rig than validation's.
  const std::string wider =
      dir.write("wider.yaml", std::string(kSynthConfig) + "baseline_m: 0.2\n");
  const std::string moved = train_error({"train", "--config", stream_train_config(dir, wider),
                                         "--data", data.file("data"), "--out", dir.file("b")});
  EXPECT_NE(moved.find("data.stream.synth_config"), std::string::npos) << moved;
  EXPECT_NE(moved.find("right camera"), std::string::npos) << moved;

  const std::string no_seed =
      train_error({"train", "--config", config, "--data", data.file("data"), "--out", dir.file("c"),
                   "--set", "data.stream.seed=null"});
  EXPECT_NE(no_seed.find("data.stream.seed"), std::string::npos) << no_seed;
}

}  // namespace
}  // namespace ego3dpose::app
