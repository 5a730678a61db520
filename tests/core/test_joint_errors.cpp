// Per-joint expected errors and confidences (core/joint_errors.hpp): what a client is told about
// each joint must match what is measured on frames like the fitting frames, rise as stage 1's
// peaks weaken, survive the checkpoint's JSON, and refuse tables that make no sense.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <ego3dpose/core/joint_errors.hpp>

namespace ego3dpose {
namespace {

// Frames whose joint errors follow their peaks: joint hand_l's error grows as its stronger view's
// peak weakens, every other joint's with the sum of its two peaks, the head's with the frame's
// mean peak; multiplicative noise on top.
struct Frames {
  std::vector<float> peaks, errors;
};

Frames make_frames(size_t n, uint64_t seed) {
  const Skeleton& skeleton = unrealego_skeleton();
  const size_t nj = static_cast<size_t>(skeleton.num_joints());
  const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
  const size_t nh = heatmap_joints.size();
  const int hand_l = skeleton.index_of("hand_l");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0F, 1.0F);
  std::lognormal_distribution<float> noise(0.0F, 0.3F);
  Frames f;
  for (size_t i = 0; i < n; ++i) {
    std::vector<float> peaks(2 * nh);
    const float frame_quality = uniform(rng);
    for (float& p : peaks)
      p = std::clamp(frame_quality * 0.5F + 0.6F * uniform(rng), 0.0F, 1.0F);
    float mean = 0.0F;
    for (float p : peaks)
      mean += p / static_cast<float>(peaks.size());
    for (size_t j = 0; j < nj; ++j) {
      float e = 0.0F;
      const auto it = std::find(heatmap_joints.begin(), heatmap_joints.end(), static_cast<int>(j));
      if (it == heatmap_joints.end()) {
        e = 150.0F - 120.0F * mean;
      } else {
        const auto h = static_cast<size_t>(it - heatmap_joints.begin());
        e = static_cast<int>(j) == hand_l ? 220.0F - 200.0F * std::max(peaks[h], peaks[nh + h])
                                          : 200.0F - 90.0F * (peaks[h] + peaks[nh + h]);
      }
      f.errors.push_back(e * noise(rng));
    }
    f.peaks.insert(f.peaks.end(), peaks.begin(), peaks.end());
  }
  return f;
}

std::vector<float> stated_errors(const JointErrorModel& model, const Frames& f,
                                 std::vector<float>* confidences = nullptr) {
  const size_t nj = model.num_joints();
  const size_t n = f.errors.size() / nj;
  std::vector<float> stated(n * nj), confidence(n * nj);
  for (size_t i = 0; i < n; ++i)
    model.predict(&f.peaks[i * 2 * model.num_heatmap_joints()], &stated[i * nj],
                  &confidence[i * nj]);
  if (confidences != nullptr) *confidences = confidence;
  return stated;
}

TEST(JointErrors, StatedErrorsMatchMeasuredOnesInEveryDecileOfNewFrames) {
  const Skeleton& skeleton = unrealego_skeleton();
  const Frames fitting = make_frames(3000, 1);
  const JointErrorModel model = JointErrorModel::fit(skeleton, fitting.peaks, fitting.errors);
  ASSERT_EQ(model.num_joints(), static_cast<size_t>(skeleton.num_joints()));
  EXPECT_EQ(model.score_of(static_cast<size_t>(skeleton.index_of("hand_l"))),
            JointErrorModel::Score::kViewMax);
  EXPECT_EQ(model.score_of(static_cast<size_t>(skeleton.index_of("foot_r"))),
            JointErrorModel::Score::kViewSum);
  EXPECT_EQ(model.score_of(static_cast<size_t>(skeleton.index_of("head"))),
            JointErrorModel::Score::kFrameMean);

  const Frames fresh = make_frames(3000, 2);
  const std::vector<ReliabilityBin> bins =
      reliability_by_decile(stated_errors(model, fresh), fresh.errors);
  ASSERT_EQ(bins.size(), 10U);
  for (const ReliabilityBin& b : bins)
    EXPECT_NEAR(b.stated_mm, b.measured_mm, 0.1 * b.measured_mm) << b.stated_mm;
  EXPECT_LT(worst_relative_miss(bins), 0.1);
  // The deciles span a real range: the statement tells good joints from bad ones.
  EXPECT_GT(bins.back().measured_mm, 2.0 * bins.front().measured_mm);
}

TEST(JointErrors, WeakerPeaksNeverStateASmallerErrorOrAHigherConfidence) {
  const Skeleton& skeleton = unrealego_skeleton();
  const Frames fitting = make_frames(2000, 3);
  const JointErrorModel model = JointErrorModel::fit(skeleton, fitting.peaks, fitting.errors);
  const size_t nh = model.num_heatmap_joints();
  const size_t nj = model.num_joints();
  std::vector<float> previous_error(nj, INFINITY), previous_confidence(nj, -1.0F);
  for (float peak = 0.0F; peak <= 1.0F; peak += 0.05F) {
    const std::vector<float> peaks(2 * nh, peak);
    std::vector<float> error(nj), confidence(nj);
    model.predict(peaks.data(), error.data(), confidence.data());
    for (size_t j = 0; j < nj; ++j) {
      EXPECT_LE(error[j], previous_error[j]) << "joint " << j << " at peak " << peak;
      EXPECT_GE(confidence[j], previous_confidence[j]) << "joint " << j << " at peak " << peak;
      EXPECT_GE(confidence[j], 0.0F);
      EXPECT_LE(confidence[j], 1.0F);
    }
    previous_error = error;
    previous_confidence = confidence;
  }
  // Confidence is the share within 10 cm: near 1 for the best-seen joints, low for the worst.
  EXPECT_GT(previous_confidence[static_cast<size_t>(skeleton.index_of("calf_l"))], 0.8F);
  const std::vector<float> weak(2 * nh, 0.0F);
  std::vector<float> error(nj), confidence(nj);
  model.predict(weak.data(), error.data(), confidence.data());
  EXPECT_LT(confidence[static_cast<size_t>(skeleton.index_of("calf_l"))], 0.3F);
}

TEST(JointErrors, TablesSurviveJsonAndBadTablesAreRefused) {
  const Skeleton& skeleton = unrealego_skeleton();
  const Frames fitting = make_frames(1000, 4);
  const JointErrorModel model = JointErrorModel::fit(skeleton, fitting.peaks, fitting.errors);
  const JointErrorModel read = JointErrorModel::from_json(model.to_json(), "m.ckpt");
  std::vector<float> c1, c2;
  EXPECT_EQ(stated_errors(model, fitting, &c1), stated_errors(read, fitting, &c2));
  EXPECT_EQ(c1, c2);

  const auto error_of = [](const std::string& text) {
    try {
      JointErrorModel::from_json(text, "m.ckpt");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of("{").find("m.ckpt: joint error tables"), std::string::npos);
  std::string text = model.to_json();
  const size_t at = text.find("\"error_mm\":[") + 12;
  std::string rising = text;
  rising.replace(at, rising.find(',', at) - at, "1");  // a first bin below the ones after it
  EXPECT_NE(error_of(rising).find("not monotone"), std::string::npos) << error_of(rising);
  std::string wrong_bins = text;
  wrong_bins.replace(wrong_bins.find("\"bins\":10"), 9, "\"bins\":7");
  EXPECT_NE(error_of(wrong_bins).find("7 bins"), std::string::npos);
}

TEST(JointErrors, FittingRefusesTooFewFramesAndMismatchedSizes) {
  const Skeleton& skeleton = unrealego_skeleton();
  const Frames few = make_frames(50, 5);
  EXPECT_THROW(JointErrorModel::fit(skeleton, few.peaks, few.errors), std::invalid_argument);
  Frames enough = make_frames(400, 6);
  enough.peaks.pop_back();
  EXPECT_THROW(JointErrorModel::fit(skeleton, enough.peaks, enough.errors), std::invalid_argument);
}

TEST(JointErrors, ReliabilityGroupsByStatedError) {
  std::vector<float> stated, measured;
  for (int i = 0; i < 100; ++i) {
    stated.push_back(static_cast<float>(i));
    measured.push_back(static_cast<float>(2 * i));
  }
  const std::vector<ReliabilityBin> bins = reliability_by_decile(stated, measured);
  ASSERT_EQ(bins.size(), 10U);
  EXPECT_DOUBLE_EQ(bins[0].stated_mm, 4.5);
  EXPECT_DOUBLE_EQ(bins[0].measured_mm, 9.0);
  EXPECT_EQ(bins[9].count, 10U);
  EXPECT_NEAR(worst_relative_miss(bins), 0.5, 1e-12);

  // The report beside them: confidences' mean and the share measured within 10 cm.
  const std::vector<float> confidence(100, 0.25F);
  std::vector<float> metres_apart(measured);
  metres_apart[0] = 150.0F;  // measured (0, 2, ..., 198): 50 of 100 within 100 mm, then one not
  const StatedErrorReport report = stated_error_report(stated, confidence, metres_apart, 0.1);
  EXPECT_EQ(report.deciles.size(), 10U);
  EXPECT_DOUBLE_EQ(report.mean_confidence, 0.25);
  EXPECT_DOUBLE_EQ(report.share_within, 0.5);
  EXPECT_THROW(stated_error_report(stated, {0.5F}, measured, 0.1), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
