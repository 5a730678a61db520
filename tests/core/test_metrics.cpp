#include <ego3dpose/core/metrics.hpp>

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace ego3dpose::metrics {
namespace {

// The synthetic skeleton of reference §11, converted from cm to metres.
Pose reference_skeleton() {
  Pose p(16, 3);
  p << 0, -8, 5, 0, 5, 10, -18, 12, 15, 18, 12, 15, -28, 35, 20, 28, 35, 20, -30, 55, 35, 26, 52,
      12, -12, 60, 40, 12, 60, 40, -14, 100, 55, 14, 100, 50, -15, 140, 70, 15, 138, 65, -15, 145,
      85, 15, 143, 80;
  return p / 100.0;
}

TEST(Metrics, MirroredPoseIsNotForgivenByProcrustes) {
  const Pose gt = reference_skeleton();
  Pose mirrored = gt;
  mirrored.col(0) *= -1.0;
  // Reference §8 test vectors.
  EXPECT_NEAR(mpjpe_mm(mirrored, gt), 325.0, 1e-6);
  EXPECT_NEAR(pa_mpjpe_mm(mirrored, gt), 85.28, 0.005);
}

TEST(Metrics, SimilarityTransformedPoseHasZeroPaError) {
  const Pose gt = reference_skeleton();
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::RowVector3d t(0.12, -0.4, 0.9);
  const Pose pred = ((1.2 * gt * r.transpose()).rowwise() + t).eval();
  EXPECT_GT(mpjpe_mm(pred, gt), 100.0);
  EXPECT_LT(pa_mpjpe_mm(pred, gt), 1e-6);
}

TEST(Metrics, MpjpeIsTheMeanJointDistanceInMillimetres) {
  const Pose gt = reference_skeleton();
  Pose pred = gt;
  pred(3, 0) += 0.016;  // one joint 16 mm off
  const Eigen::VectorXd e = joint_errors_mm(pred, gt);
  EXPECT_NEAR(e[3], 16.0, 1e-9);
  EXPECT_NEAR(mpjpe_mm(pred, gt), 1.0, 1e-9);
  EXPECT_THROW(mpjpe_mm(pred.topRows(3), gt), std::invalid_argument);
}

TEST(MetricAccumulator, AveragesFramesOverallAndPerCategory) {
  const Pose gt = reference_skeleton();
  std::vector<int> all(16);
  for (int j = 0; j < 16; ++j) all[static_cast<size_t>(j)] = j;
  MetricAccumulator acc(all);
  Pose off10 = gt, off30 = gt, off50 = gt;
  off10.rowwise() += Eigen::RowVector3d(0.010, 0, 0);
  off30.rowwise() += Eigen::RowVector3d(0, 0.030, 0);
  off50.rowwise() += Eigen::RowVector3d(0, 0, 0.050);
  acc.add("001", off10, gt);
  acc.add("001", off30, gt);
  acc.add("023", off50, gt);
  const auto overall = acc.overall();
  EXPECT_EQ(overall.frames, 3u);
  EXPECT_NEAR(overall.mpjpe_mm, 30.0, 1e-9);
  EXPECT_NEAR(overall.pa_mpjpe_mm, 0.0, 1e-6);  // pure translations
  ASSERT_EQ(overall.per_joint_mm.size(), 16u);
  EXPECT_NEAR(overall.per_joint_mm[5], 30.0, 1e-9);
  const auto cats = acc.per_category();
  ASSERT_EQ(cats.size(), 2u);
  EXPECT_NEAR(cats.at("001").mpjpe_mm, 20.0, 1e-9);
  EXPECT_EQ(cats.at("023").frames, 1u);
  EXPECT_EQ(acc.all_joint_errors_mm().size(), 48u);
}

TEST(MetricAccumulator, CountsOnlyEvaluatedJoints) {
  const Pose gt = reference_skeleton();
  Pose pred = gt;
  pred(0, 2) += 1.0;  // the head is 1 m off, but not evaluated (as for EgoCap)
  std::vector<int> without_head;
  for (int j = 1; j < 16; ++j) without_head.push_back(j);
  MetricAccumulator acc(without_head);
  acc.add("x", pred, gt);
  EXPECT_NEAR(acc.overall().mpjpe_mm, 0.0, 1e-9);
  EXPECT_EQ(acc.overall().per_joint_mm.size(), 15u);
}

}  // namespace
}  // namespace ego3dpose::metrics
