#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/model/lifter_context.hpp>

namespace ego3dpose::model {

std::vector<float> lifter_context_row(const LifterConfig& config, const LifterContext& context) {
  std::vector<float> row;
  row.reserve(static_cast<size_t>(lifter_context_features(config)));
  if (config.gravity_input) {
    if (context.down_left) {
      const float n = context.down_left->norm();
      if (!(std::abs(n - 1.0F) <= 0.01F)) {
        throw std::invalid_argument("lifter context: down has length " + std::to_string(n) +
                                    ", not 1");
      }
      row.insert(row.end(), context.down_left->data(), context.down_left->data() + 3);
      row.push_back(1.0F);
    } else {
      row.insert(row.end(), 4, 0.0F);
    }
  }
  if (config.height_input) {
    if (context.height_m) {
      const float h = *context.height_m;
      if (!(h >= 0.5F && h <= 2.5F)) {
        throw std::invalid_argument("lifter context: a height of " + std::to_string(h) +
                                    " m is outside 0.5–2.5 m");
      }
      row.push_back((h - kLifterMeanHeightM) / kLifterHeightScaleM);
      row.push_back(1.0F);
    } else {
      row.insert(row.end(), 2, 0.0F);
    }
  }
  return row;
}

void LifterContextOptions::load_errors(ConfigReader& reader) {
  reader.get("tilt_error_deg", tilt_error_deg);
  reader.check(tilt_error_deg >= 0.0 && tilt_error_deg <= 45.0, "tilt_error_deg",
               "must be in [0, 45] degrees");
  reader.get("height_error_m", height_error_m);
  reader.check(height_error_m >= 0.0 && height_error_m <= 0.5, "height_error_m",
               "must be in [0, 0.5] m");
}

LifterContext lifter_context_from_truth(const std::vector<float>& down_left,
                                        const std::vector<float>& pose_local_m,
                                        const LifterContextOptions& options, std::mt19937_64& rng) {
  LifterContext context;
  if (options.gravity && down_left.size() == 3) {
    context.down_left =
        tilted_down(Eigen::Vector3f(down_left[0], down_left[1], down_left[2]).normalized(),
                    options.tilt_error_deg, rng);
  }
  if (options.height && pose_local_m.size() == 16 * 3) {
    std::normal_distribution<double> error(0.0, options.height_error_m);
    const double stated =
        stature_from_pose(pose_local_m) + (options.height_error_m > 0.0 ? error(rng) : 0.0);
    context.height_m = static_cast<float>(std::clamp(stated, 0.5, 2.5));
  }
  return context;
}

}  // namespace ego3dpose::model
