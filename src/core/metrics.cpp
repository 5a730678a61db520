#include <stdexcept>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <ego3dpose/core/metrics.hpp>

namespace ego3dpose::metrics {
namespace {

constexpr double kMillimetresPerMetre = 1000.0;

void require_same_shape(const Pose& a, const Pose& b) {
  if (a.rows() != b.rows() || a.rows() == 0) {
    throw std::invalid_argument("metrics: prediction has " + std::to_string(a.rows()) +
                                " joints, ground truth " + std::to_string(b.rows()));
  }
}

double sign(double x) {
  return static_cast<double>((x > 0.0) - (x < 0.0));
}

}  // namespace

Eigen::VectorXd joint_errors_mm(const Pose& prediction, const Pose& ground_truth) {
  require_same_shape(prediction, ground_truth);
  return (prediction - ground_truth).rowwise().norm() * kMillimetresPerMetre;
}

double mpjpe_mm(const Pose& prediction, const Pose& ground_truth) {
  return joint_errors_mm(prediction, ground_truth).mean();
}

Pose procrustes_aligned(const Pose& prediction, const Pose& ground_truth) {
  require_same_shape(prediction, ground_truth);
  // Points as columns (3×N), as in the reference.
  const Eigen::Matrix3Xd s1 = prediction.transpose();
  const Eigen::Matrix3Xd s2 = ground_truth.transpose();
  const Eigen::Vector3d mu1 = s1.rowwise().mean();
  const Eigen::Vector3d mu2 = s2.rowwise().mean();
  const Eigen::Matrix3Xd x1 = s1.colwise() - mu1;
  const Eigen::Matrix3Xd x2 = s2.colwise() - mu2;
  const double var1 = x1.squaredNorm();
  const Eigen::Matrix3d k = x1 * x2.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(k, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  // No reflections: a mirrored prediction is not forgiven. sign(0) = 0 as numpy's.
  Eigen::Matrix3d z = Eigen::Matrix3d::Identity();
  z(2, 2) = sign((u * v.transpose()).determinant());
  const Eigen::Matrix3d r = v * z * u.transpose();
  const double scale = var1 > 0.0 ? (r * k).trace() / var1 : 1.0;
  const Eigen::Vector3d t = mu2 - scale * r * mu1;
  const Eigen::Matrix3Xd aligned = (scale * r * s1).colwise() + t;
  return aligned.transpose();
}

double pa_mpjpe_mm(const Pose& prediction, const Pose& ground_truth) {
  return mpjpe_mm(procrustes_aligned(prediction, ground_truth), ground_truth);
}

MetricAccumulator::MetricAccumulator(std::vector<int> evaluated_joints)
    : joints_(std::move(evaluated_joints)) {
  if (joints_.empty()) throw std::invalid_argument("MetricAccumulator: no joints to evaluate");
}

void MetricAccumulator::accumulate(Sums& sums, const Eigen::VectorXd& errors,
                                   const Eigen::VectorXd& pa_errors) {
  if (sums.per_joint.empty()) {
    sums.per_joint.assign(joints_.size(), 0.0);
    sums.per_joint_pa.assign(joints_.size(), 0.0);
  }
  ++sums.frames;
  sums.mpjpe += errors.mean();
  sums.pa_mpjpe += pa_errors.mean();
  for (size_t j = 0; j < joints_.size(); ++j) {
    sums.per_joint[j] += errors[static_cast<Eigen::Index>(j)];
    sums.per_joint_pa[j] += pa_errors[static_cast<Eigen::Index>(j)];
  }
}

void MetricAccumulator::add(const std::string& category, const Pose& prediction,
                            const Pose& ground_truth) {
  require_same_shape(prediction, ground_truth);
  Pose pred(static_cast<Eigen::Index>(joints_.size()), 3);
  Pose gt(static_cast<Eigen::Index>(joints_.size()), 3);
  for (size_t j = 0; j < joints_.size(); ++j) {
    if (joints_[j] < 0 || joints_[j] >= prediction.rows()) {
      throw std::invalid_argument("MetricAccumulator: joint " + std::to_string(joints_[j]) +
                                  " is outside a pose of " + std::to_string(prediction.rows()));
    }
    pred.row(static_cast<Eigen::Index>(j)) = prediction.row(joints_[j]);
    gt.row(static_cast<Eigen::Index>(j)) = ground_truth.row(joints_[j]);
  }
  const Eigen::VectorXd errors = joint_errors_mm(pred, gt);
  const Eigen::VectorXd pa_errors = joint_errors_mm(procrustes_aligned(pred, gt), gt);
  accumulate(overall_, errors, pa_errors);
  accumulate(categories_[category], errors, pa_errors);
  all_joint_errors_mm_.insert(all_joint_errors_mm_.end(), errors.data(),
                              errors.data() + errors.size());
}

ErrorSummary MetricAccumulator::summarise(const Sums& sums) {
  ErrorSummary out;
  out.frames = sums.frames;
  if (sums.frames == 0) return out;
  const double n = static_cast<double>(sums.frames);
  out.mpjpe_mm = sums.mpjpe / n;
  out.pa_mpjpe_mm = sums.pa_mpjpe / n;
  for (double v : sums.per_joint)
    out.per_joint_mm.push_back(v / n);
  for (double v : sums.per_joint_pa)
    out.per_joint_pa_mm.push_back(v / n);
  return out;
}

ErrorSummary MetricAccumulator::overall() const {
  return summarise(overall_);
}

std::map<std::string, ErrorSummary> MetricAccumulator::per_category() const {
  std::map<std::string, ErrorSummary> out;
  for (const auto& [name, sums] : categories_)
    out[name] = summarise(sums);
  return out;
}

}  // namespace ego3dpose::metrics
