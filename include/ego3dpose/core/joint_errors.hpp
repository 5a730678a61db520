#pragma once
// What the daemon states about each joint of a pose (issue 35; docs/model.md "Per-joint
// confidence"): its expected error in millimetres, and a confidence, the chance that the joint
// lies within `within_m` of the truth. Both are looked up from stage 1's heatmap peaks in tables
// fitted on validation frames against the lifter's measured errors there, so that on frames like
// those the error stated is the error measured.
//
// Each joint's score is one of three, chosen per joint when fitting (the one whose bins explain
// most of the joint's error variance): the sum of its two views' peaks (seen in both views), the
// larger of them (seen in one), or the mean peak over all joints of both views (how well the
// frame as a whole is seen; the only one for the head, which has no heatmap). Tables are
// monotone: a higher score never states a larger error or a lower confidence.
//
// Thread contract: immutable after fit or parse; predict() from any thread.

#include <cstddef>
#include <string>
#include <vector>

#include <ego3dpose/core/skeleton.hpp>

namespace ego3dpose {

class JointErrorModel {
 public:
  static constexpr int kBins = 10;
  // The distance a confidence is the chance of being within, unless fit() is told another.
  static constexpr double kDefaultWithinM = 0.1;
  enum class Score { kViewSum, kViewMax, kFrameMean };

  JointErrorModel() = default;

  // `peaks`: frames × 2·NH heatmap peak values (the left view's NH, then the right's, in
  // skeleton.heatmap_joints() order); `errors_mm`: frames × J joint errors (skeleton order).
  // Throws std::invalid_argument for sizes that disagree or fewer than 20·kBins frames.
  static JointErrorModel fit(const Skeleton& skeleton, const std::vector<float>& peaks,
                             const std::vector<float>& errors_mm,
                             double within_m = kDefaultWithinM);

  bool empty() const { return joints_.empty(); }
  size_t num_joints() const { return joints_.size(); }
  size_t num_heatmap_joints() const { return heatmap_joints_; }
  double within_m() const { return within_m_; }
  Score score_of(size_t joint) const { return joints_.at(joint).score; }

  // One frame: `peaks` 2·NH values in; J expected errors (mm) and J confidences (0..1) out.
  void predict(const float* peaks, float* error_mm, float* confidence) const;

  // The tables as JSON (a checkpoint's "joint_errors" section).
  std::string to_json() const;
  // Throws std::runtime_error starting with `what` for malformed JSON or tables that are not
  // monotone, of the wrong size or not finite.
  static JointErrorModel from_json(const std::string& text, const std::string& what);

 private:
  struct Joint {
    Score score = Score::kFrameMean;
    int heatmap = -1;               // index among the heatmap joints; −1: none (the head)
    std::vector<float> edges;       // kBins − 1 ascending score edges
    std::vector<float> error_mm;    // kBins, non-increasing
    std::vector<float> confidence;  // kBins, non-decreasing
  };
  float score(const Joint& joint, const float* peaks, float frame_mean) const;

  size_t heatmap_joints_ = 0;
  double within_m_ = 0.1;
  std::vector<Joint> joints_;
};

const char* joint_error_score_name(JointErrorModel::Score score);  // "view_sum", ...

// Reliability of stated errors: the (frame, joint) pairs grouped into deciles of their stated
// error, and per decile the mean stated and mean measured error.
struct ReliabilityBin {
  double stated_mm = 0.0;
  double measured_mm = 0.0;
  size_t count = 0;
};
std::vector<ReliabilityBin> reliability_by_decile(const std::vector<float>& stated_mm,
                                                  const std::vector<float>& measured_mm);
// The largest |measured − stated| / measured over the bins (0 for none).
double worst_relative_miss(const std::vector<ReliabilityBin>& bins);

// What `keypoints --from` and `eval` report of a model's stated errors: the deciles, their worst
// miss, and the mean stated confidence beside the share of joints measured within `within_m`.
struct StatedErrorReport {
  std::vector<ReliabilityBin> deciles;
  double worst_relative_miss = 0.0;
  double mean_confidence = 0.0;
  double share_within = 0.0;
};
// One entry per (frame, joint) in each vector. Throws std::invalid_argument for sizes that differ.
StatedErrorReport stated_error_report(const std::vector<float>& stated_mm,
                                      const std::vector<float>& confidence,
                                      const std::vector<float>& measured_mm, double within_m);

}  // namespace ego3dpose
