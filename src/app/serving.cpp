#include "serving.hpp"

#include <algorithm>
#include <cmath>

namespace ego3dpose::app {

void EstimatorModel::estimate(const float* input, PoseFrame& out) {
  const model::PoseEstimate e = estimator_.estimate(input);
  std::copy_n(e.joints_m.begin(), std::min(e.joints_m.size(), out.joints_m.size()),
              out.joints_m.begin());
  std::copy_n(e.limb_directions.begin(),
              std::min(e.limb_directions.size(), out.limb_directions.size()),
              out.limb_directions.begin());
  out.joints_2d_px = PoseFrame::nan_joints_2d();
  std::copy_n(e.joints_2d_px.begin(), std::min(e.joints_2d_px.size(), out.joints_2d_px.size()),
              out.joints_2d_px.begin());
  out.valid = true;
  // The limb path is trained to output unit vectors; how far their norms stray from 1 is the
  // only confidence-like signal the network has (reference §10.4): 1 for unit norms, falling
  // off as e^(−4·|‖v‖ − 1|), averaged over the limbs.
  float confidence = 1.0f;
  if (!e.limb_norms.empty()) {
    float sum = 0.0f;
    for (float n : e.limb_norms)
      sum += std::exp(-std::abs(n - 1.0f) * 4.0f);
    confidence = sum / static_cast<float>(e.limb_norms.size());
  }
  out.confidence = confidence;
  if (smoother_) smoother_->apply(out);
}

}  // namespace ego3dpose::app
