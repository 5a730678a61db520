// PoseEstimator: a saved network gives the same pose (in metres) through the torch-free API as
// when run directly; batches equal single pairs; heatmaps on request; bad files are rejected.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/checkpoint_format.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/pose_estimator.hpp>

#include "model/model_test_util.hpp"
#include "support/joint_error_tables.hpp"

namespace ego3dpose::model {
namespace {

namespace fs = std::filesystem;

struct Fixture {
  explicit Fixture(Variant variant, const std::string& name) {
    dir = fs::temp_directory_path() / ("ego3dpose_pe_" + std::to_string(::getpid()) + name);
    fs::create_directories(dir);
    torch::manual_seed(21);
    net = Ego3DPoseNet(test_util::tiny_config(variant));
    test_util::randomise_pose_output(net->autoencoder);
    // Inference applies the stage-2 standardisation the checkpoint carries.
    net->autoencoder->set_pose_statistics(torch::randn({16, 3}), torch::rand({16, 3}) + 0.5);
    net->train();
    (void)net->forward(torch::randn({4, 3, 64, 64}), torch::randn({4, 3, 64, 64}));
    net->eval();
    path = (dir / "m.ckpt").string();
    CheckpointInfo info;
    info.stage = "stage2";
    save_model(path, info, net);
  }
  ~Fixture() { fs::remove_all(dir); }
  fs::path dir;
  std::string path;
  Ego3DPoseNet net{nullptr};
};

std::vector<float> random_pairs(int batch, int size, uint64_t seed) {
  torch::manual_seed(seed);
  torch::Tensor t = torch::randn({batch, 2, 3, size, size});
  return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
}

TEST(PoseEstimator, MatchesDirectForwardInMetres) {
  Fixture f(Variant::kFull, "full");
  PoseEstimatorConfig config;
  config.checkpoint = f.path;
  config.threads = 1;
  PoseEstimator estimator(config);
  ASSERT_EQ(estimator.image_size(), 64);
  ASSERT_EQ(estimator.floats_per_pair(), 2U * 3U * 64U * 64U);
  EXPECT_EQ(estimator.model_config().variant, Variant::kFull);

  std::vector<float> data = random_pairs(1, 64, 3);
  PoseEstimate e = estimator.estimate(data.data(), /*with_heatmaps=*/true);
  torch::Tensor pairs = torch::from_blob(data.data(), {1, 2, 3, 64, 64});
  torch::NoGradGuard no_grad;
  Ego3DPoseOutput direct = f.net->forward(pairs.select(1, 0), pairs.select(1, 1));
  ASSERT_EQ(e.joints_m.size(), 48U);
  for (int j = 0; j < 16; ++j) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(e.joints_m[static_cast<size_t>(j * 3 + k)],
                  direct.stage2.pose[0][j][k].item<float>() * 0.01F, 1e-5F);
    }
  }
  ASSERT_EQ(e.limb_directions.size(), 42U);
  ASSERT_EQ(e.limb_norms.size(), 14U);
  for (int l = 0; l < 14; ++l) {
    torch::Tensor raw = direct.stage2.limb_rot[0].slice(0, l * 3, l * 3 + 3);
    EXPECT_NEAR(e.limb_norms[static_cast<size_t>(l)], raw.norm().item<float>(), 1e-4F);
    EXPECT_NEAR(e.limb_directions[static_cast<size_t>(l * 3)], (raw[0] / raw.norm()).item<float>(),
                1e-4F);
  }
  EXPECT_EQ(e.joint_heatmaps.size(), 30U * 16U * 16U);
  EXPECT_EQ(e.pe_heatmaps.size(), 56U * 16U * 16U);
  EXPECT_NEAR(e.pe_heatmaps[5], direct.pe_heatmaps.flatten()[5].item<float>(), 1e-5F);

  PoseEstimate without = estimator.estimate(data.data());
  EXPECT_TRUE(without.joint_heatmaps.empty());
  EXPECT_TRUE(without.pe_heatmaps.empty());
}

TEST(PoseEstimator, BatchEqualsSinglePairs) {
  Fixture f(Variant::kFull, "batch");
  PoseEstimatorConfig config;
  config.checkpoint = f.path;
  config.channels_last = false;
  PoseEstimator estimator(config);
  std::vector<float> data = random_pairs(3, 64, 4);
  std::vector<PoseEstimate> batch = estimator.estimate_batch(data.data(), 3);
  ASSERT_EQ(batch.size(), 3U);
  for (size_t b = 0; b < 3; ++b) {
    PoseEstimate single = estimator.estimate(data.data() + b * estimator.floats_per_pair());
    for (size_t i = 0; i < single.joints_m.size(); ++i) {
      EXPECT_NEAR(batch[b].joints_m[i], single.joints_m[i], 1e-5F);
    }
  }
  EXPECT_GT(std::abs(batch[0].joints_m[3] - batch[1].joints_m[3]), 0.0F);
}

// model.mirror_average overrides the checkpoint's setting: the keypoints (here of a model
// without a lifter, as when caching keypoints for a lifter trained with it) come from the
// averaged maps.
TEST(PoseEstimator, MirrorAverageOverrideReadsKeypointsFromTheAveragedMaps) {
  Fixture f(Variant::kFull, "mirror");
  std::vector<float> data = random_pairs(1, 64, 5);
  PoseEstimatorConfig config;
  config.checkpoint = f.path;
  config.threads = 1;
  ConfigReader reader = ConfigReader::from_string(
      "checkpoint: " + f.path + "\nthreads: 1\nmirror_average: true\n", "estimator.yaml");
  PoseEstimatorConfig mirrored;
  mirrored.load(reader);
  ASSERT_TRUE(mirrored.mirror_average.has_value());
  const PoseEstimate plain = PoseEstimator(config).estimate(data.data(), true);
  PoseEstimator estimator(mirrored);
  EXPECT_TRUE(estimator.model_config().lifter.mirror_average);
  const PoseEstimate averaged = estimator.estimate(data.data(), true);

  torch::Tensor pairs = torch::from_blob(data.data(), {1, 2, 3, 64, 64});
  torch::NoGradGuard no_grad;
  torch::Tensor maps, pe;
  f.net->set_mirror_average(true);
  f.net->mirror_averaged_heatmaps(pairs.select(1, 0), pairs.select(1, 1), maps, pe);
  ASSERT_EQ(averaged.joint_heatmaps.size(), static_cast<size_t>(maps.numel()));
  EXPECT_NEAR(averaged.joint_heatmaps[17], maps.flatten()[17].item<float>(), 1e-5F);
  EXPECT_NE(averaged.keypoints_uv, plain.keypoints_uv);
}

TEST(PoseEstimator, VariantWithoutLimbPathDerivesDirectionsFromJoints) {
  Fixture f(Variant::kBaseline, "baseline");
  PoseEstimatorConfig config;
  config.checkpoint = f.path;
  PoseEstimator estimator(config);
  std::vector<float> data = random_pairs(1, 64, 5);
  PoseEstimate e = estimator.estimate(data.data(), true);
  EXPECT_TRUE(e.limb_norms.empty());
  EXPECT_TRUE(e.pe_heatmaps.empty());
  EXPECT_EQ(e.joint_heatmaps.size(), 30U * 16U * 16U);
  // Limb 0: neck (1) → upperarm_l (2).
  float d[3];
  float n = 0.0F;
  for (int k = 0; k < 3; ++k) {
    d[k] = e.joints_m[static_cast<size_t>(2 * 3 + k)] - e.joints_m[static_cast<size_t>(3 + k)];
    n += d[k] * d[k];
  }
  n = std::sqrt(n);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(e.limb_directions[static_cast<size_t>(k)], d[k] / n, 1e-4F);
}

TEST(PoseEstimator, HistorySlotsTakeTheFrameNearestEachSlotsTimeOrRepeatAcrossAGap) {
  constexpr int64_t kMs = 1000000;
  const int64_t interval = 66666667;  // 15 Hz slots over a 30 Hz camera
  EXPECT_EQ(history_slots({0, 33 * kMs, 67 * kMs, 100 * kMs, 133 * kMs}, 2, interval),
            (std::vector<size_t>{4, 2, 0}));
  // A 25 Hz camera: the nearest frames, 13 ms from the slots' times.
  EXPECT_EQ(history_slots({0, 40 * kMs, 80 * kMs, 120 * kMs, 160 * kMs}, 2, interval),
            (std::vector<size_t>{4, 2, 1}));
  // Half a second without frames: the current frame stands in for the missing ones.
  EXPECT_EQ(history_slots({0, 500 * kMs}, 2, interval), (std::vector<size_t>{1, 1, 1}));
  EXPECT_EQ(history_slots({7}, 3, interval), (std::vector<size_t>{0, 0, 0, 0}));
  EXPECT_THROW(history_slots({}, 1, interval), std::invalid_argument);
}

// A temporal lifter's estimator remembers the frames before: consecutive calls, a batch, and
// capture times give the same windows; a gap, time going backwards or reset_history() start a
// still history as a fresh estimator has.
TEST(PoseEstimator, ATemporalLifterReadsTheFramesBeforeAndStartsAgainAfterAReset) {
  const fs::path dir =
      fs::temp_directory_path() / ("ego3dpose_pe_" + std::to_string(::getpid()) + "temporal");
  fs::create_directories(dir);
  ModelConfig model = test_util::tiny_lifter_config();
  model.lifter.history = 2;
  torch::manual_seed(8);
  Ego3DPoseNet net(model);
  {
    torch::NoGradGuard no_grad;
    net->lifter->members.front()->output->weight.normal_(0.0, 0.5);
  }
  CheckpointInfo info;
  info.model = model;
  info.stage = "lifter";
  const std::string path = (dir / "m.ckpt").string();
  save_model(path, info, net);
  PoseEstimatorConfig config;
  config.checkpoint = path;
  config.threads = 1;
  config.channels_last = false;
  const std::vector<float> data = random_pairs(2, 64, 9);
  const float* a = data.data();
  auto fresh = [&](const float* pair) { return PoseEstimator(config).estimate(pair).joints_m; };
  const std::vector<float> a_alone = fresh(a);
  {
    // A stream's first frame reads a still history: the network's own forward() pose.
    net->eval();
    torch::NoGradGuard no_grad;
    const torch::Tensor pair = torch::from_blob(const_cast<float*>(a), {1, 2, 3, 64, 64});
    const torch::Tensor direct =
        net->forward(pair.select(1, 0), pair.select(1, 1)).stage2.pose.flatten() *
        model.normalisation.pose_unit_m;
    ASSERT_EQ(a_alone.size(), static_cast<size_t>(direct.numel()));
    for (size_t i = 0; i < a_alone.size(); ++i)
      EXPECT_NEAR(a_alone[i], direct[static_cast<int64_t>(i)].item<float>(), 1e-5F);
  }

  PoseEstimator estimator(config);
  const float* b = a + estimator.floats_per_pair();
  EXPECT_EQ(estimator.estimate(a).joints_m, a_alone);  // the warm-up left no history
  const std::vector<float> b_after_a = estimator.estimate(b).joints_m;
  const std::vector<float> b_alone = fresh(b);
  EXPECT_NE(b_after_a, b_alone);
  estimator.reset_history();
  EXPECT_EQ(estimator.estimate(b).joints_m, b_alone);

  // A batch's pairs follow one another.
  PoseEstimator batched(config);
  const std::vector<PoseEstimate> both = batched.estimate_batch(data.data(), 2);
  for (size_t i = 0; i < b_after_a.size(); ++i)
    EXPECT_NEAR(both[1].joints_m[i], b_after_a[i], 1e-5F);

  // Capture times: one slot apart reads the earlier frame; a gap or time going backwards does not.
  const auto interval = static_cast<int64_t>(std::llround(model.lifter.history_interval_s * 1e9));
  PoseEstimator timed(config);
  (void)timed.estimate(a, false, 0);
  const std::vector<float> b_timed = timed.estimate(b, false, interval).joints_m;
  for (size_t i = 0; i < b_after_a.size(); ++i)
    EXPECT_NEAR(b_timed[i], b_after_a[i], 1e-5F);
  (void)timed.estimate(a, false, 2 * interval);
  EXPECT_EQ(timed.estimate(b, false, 10 * interval).joints_m, b_alone);
  (void)timed.estimate(a, false, 11 * interval);
  EXPECT_EQ(timed.estimate(b, false, 0).joints_m, b_alone);
  fs::remove_all(dir);
}

// The checkpoint's joint error tables (`keypoints --fit-joint-errors`) state each joint's expected
// error and confidence from the estimate's own stage-1 peaks; tables that do not parse, or that
// are for another skeleton, refuse the checkpoint with its path.
TEST(PoseEstimator, JointErrorTablesStateEachJointsErrorFromItsPeaks) {
  Fixture f(Variant::kFull, "joint_errors");
  const JointErrorModel tables = test::graded_joint_error_tables();
  CheckpointFile file = read_checkpoint(f.path);
  const auto with_section = [&](const std::string& name, const std::string& json) {
    auto sections = file.sections;
    sections["joint_errors"] = json;
    const std::string path = (f.dir / name).string();
    write_checkpoint(path, file.info, sections);
    return path;
  };
  PoseEstimatorConfig config;
  config.checkpoint = with_section("stated.ckpt", tables.to_json());
  config.threads = 1;
  PoseEstimator estimator(config);
  EXPECT_TRUE(estimator.states_joint_errors());
  const std::vector<float> data = random_pairs(2, 64, 9);
  for (const PoseEstimate& e : estimator.estimate_batch(data.data(), 2)) {
    ASSERT_EQ(e.joint_error_mm.size(), 16U);
    ASSERT_EQ(e.joint_confidence.size(), 16U);
    std::vector<float> want_error(16), want_confidence(16);
    tables.predict(e.keypoint_confidence.data(), want_error.data(), want_confidence.data());
    EXPECT_EQ(e.joint_error_mm, want_error);
    EXPECT_EQ(e.joint_confidence, want_confidence);
  }
  config.checkpoint = f.path;  // no tables: nothing stated
  PoseEstimator plain(config);
  EXPECT_FALSE(plain.states_joint_errors());
  EXPECT_TRUE(plain.estimate(data.data()).joint_error_mm.empty());

  config.checkpoint = with_section("broken.ckpt", "{\"bins\": 10");
  try {
    PoseEstimator broken(config);
    FAIL() << "broken joint error tables were accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.ckpt: joint error tables"), std::string::npos)
        << e.what();
  }
  std::string other = tables.to_json();
  other.replace(other.find("\"heatmap_joints\":15"), 19, "\"heatmap_joints\":17");
  config.checkpoint = with_section("other.ckpt", other);
  EXPECT_THROW(PoseEstimator{config}, CheckpointError);
}

// A model that reads down states the errors of its tables fitted told down for the frames it is
// told down, and the others' for the rest.
TEST(PoseEstimator, FramesToldDownStateTheTablesFittedToldDown) {
  const fs::path dir =
      fs::temp_directory_path() / ("ego3dpose_pe_" + std::to_string(::getpid()) + "told_down");
  fs::create_directories(dir);
  ModelConfig model = test_util::tiny_lifter_config();
  model.lifter.gravity_input = true;
  torch::manual_seed(8);
  Ego3DPoseNet net(model);
  CheckpointInfo info;
  info.model = model;
  info.stage = "lifter";
  const std::string plain = (dir / "plain.ckpt").string();
  save_model(plain, info, net);
  CheckpointFile file = read_checkpoint(plain);
  const JointErrorModel without_down = test::graded_joint_error_tables();
  const JointErrorModel with_down = test::graded_joint_error_tables(0.5F);
  file.sections["joint_errors"] = without_down.to_json();
  file.sections["joint_errors_with_down"] = with_down.to_json();
  const std::string both = (dir / "both.ckpt").string();
  write_checkpoint(both, file.info, file.sections);
  PoseEstimatorConfig config;
  config.checkpoint = both;
  config.threads = 1;
  PoseEstimator estimator(config);
  const std::vector<float> data = random_pairs(1, 64, 4);
  LifterContext told;
  told.down_left = Eigen::Vector3f(0.0F, 0.7F, 0.714F);
  for (const auto& [context, tables] :
       {std::pair{LifterContext{}, &without_down}, std::pair{told, &with_down}}) {
    const PoseEstimate e = estimator.estimate(data.data(), false, std::nullopt, context);
    std::vector<float> want(16), confidence(16);
    tables->predict(e.keypoint_confidence.data(), want.data(), confidence.data());
    EXPECT_EQ(e.joint_error_mm, want);
  }
  // Tables told down alone are refused: frames without down would state nothing.
  file.sections.erase("joint_errors");
  const std::string only = (dir / "only.ckpt").string();
  write_checkpoint(only, file.info, file.sections);
  config.checkpoint = only;
  EXPECT_THROW(PoseEstimator{config}, CheckpointError);
  fs::remove_all(dir);
}

TEST(PoseEstimator, BadCheckpointIsRejected) {
  PoseEstimatorConfig config;
  config.checkpoint = "/nonexistent/model.ckpt";
  EXPECT_THROW(PoseEstimator{config}, CheckpointError);
}

}  // namespace
}  // namespace ego3dpose::model
