#pragma once
// Pose-error metrics exactly as the released evaluation (reference §8): MPJPE, and PA-MPJPE with
// a similarity Procrustes alignment (rotation, translation and scale; reflections not allowed).
// Inputs in metres, results in millimetres.
//
// Thread contract: the free functions are pure; a MetricAccumulator is thread-bound.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::metrics {

// N joints × 3, metres.
using Pose = Eigen::Matrix<double, Eigen::Dynamic, 3>;

// Euclidean error per joint, millimetres.
Eigen::VectorXd joint_errors_mm(const Pose& prediction, const Pose& ground_truth);
double mpjpe_mm(const Pose& prediction, const Pose& ground_truth);
// The prediction mapped onto the ground truth by the best similarity transform
// s·R·p + t with det(R) = +1 (reference §8 steps 1–10).
Pose procrustes_aligned(const Pose& prediction, const Pose& ground_truth);
double pa_mpjpe_mm(const Pose& prediction, const Pose& ground_truth);

struct ErrorSummary {
  size_t frames = 0;
  double mpjpe_mm = 0.0;
  double pa_mpjpe_mm = 0.0;
  std::vector<double> per_joint_mm;     // mean error per evaluated joint
  std::vector<double> per_joint_pa_mm;  // the same after alignment
};

// Aggregates per frame (every frame weighted equally, as the reference's running mean), overall
// and per motion category.
class MetricAccumulator {
 public:
  // `evaluated_joints` selects the joints that count (e.g. Skeleton::evaluated_joints()).
  explicit MetricAccumulator(std::vector<int> evaluated_joints);

  void add(const std::string& category, const Pose& prediction, const Pose& ground_truth);

  ErrorSummary overall() const;
  std::map<std::string, ErrorSummary> per_category() const;
  // Every (frame, joint) error in mm, for error CDFs.
  const std::vector<double>& all_joint_errors_mm() const { return all_joint_errors_mm_; }

 private:
  struct Sums {
    size_t frames = 0;
    double mpjpe = 0.0;
    double pa_mpjpe = 0.0;
    std::vector<double> per_joint;
    std::vector<double> per_joint_pa;
  };
  static ErrorSummary summarise(const Sums& sums);
  void accumulate(Sums& sums, const Eigen::VectorXd& errors, const Eigen::VectorXd& pa_errors);

  std::vector<int> joints_;
  Sums overall_;
  std::map<std::string, Sums> categories_;
  std::vector<double> all_joint_errors_mm_;
};

}  // namespace ego3dpose::metrics
