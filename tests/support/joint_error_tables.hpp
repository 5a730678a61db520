#pragma once
// Joint error tables (core/joint_errors.hpp) fitted on made-up frames: all peaks of a frame at
// one quality q in [0, 1), every joint's error (250 − 200 q) mm, scaled by 1 + `per_joint` × its
// index. For tests that need a checkpoint that states errors.

#include <vector>

#include <ego3dpose/core/joint_errors.hpp>

namespace ego3dpose::test {

inline JointErrorModel graded_joint_error_tables(float per_joint = 0.0F) {
  const Skeleton& skeleton = unrealego_skeleton();
  const size_t nh = skeleton.heatmap_joints().size();
  std::vector<float> peaks, errors;
  for (int i = 0; i < 400; ++i) {
    const float quality = static_cast<float>(i % 40) / 40.0F;
    peaks.insert(peaks.end(), 2 * nh, quality);
    for (int j = 0; j < skeleton.num_joints(); ++j)
      errors.push_back((250.0F - 200.0F * quality) * (1.0F + per_joint * static_cast<float>(j)));
  }
  return JointErrorModel::fit(skeleton, peaks, errors);
}

}  // namespace ego3dpose::test
