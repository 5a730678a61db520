#pragma once
// What the geometric lifter may know of a frame besides its keypoints (docs/model.md "Gravity and
// height"): which way is down in the left camera's frame, from the headset's IMU through the
// attitude filter, and the wearer's standing height from the config. Either may be missing (no
// IMU, an IMU that stalled, no height configured); the network then reads a flag that says so,
// which is how one model serves with and without them. Torch-free.
//
// Thread contract: plain values and free functions.

#include <optional>
#include <random>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::model {

struct LifterContext {
  std::optional<Eigen::Vector3f> down_left;  // unit vector, left camera's frame (OpenCV axes)
  std::optional<float> height_m;             // standing height, metres
};

// The height a network input of 0 stands for, and the spread that maps to 1.
inline constexpr float kLifterMeanHeightM = 1.75F;
inline constexpr float kLifterHeightScaleM = 0.10F;

// The lifter's context features of one frame (lifter_context_features(config) floats): with
// gravity_input, down (zero when unknown) and 1/0 for known; with height_input, the standardised
// height (zero when unknown) and its flag. Throws std::invalid_argument for a down vector that is
// not unit length (±1 %) or a height outside 0.5–2.5 m, which would be a caller's bug.
std::vector<float> lifter_context_row(const LifterConfig& config, const LifterContext& context);

// A frame's context as a headset would know it, from the truth of a dataset frame or keypoint
// sample: down (`down_left`, 3 floats or empty) tilted by an attitude filter's error, and the
// height the leg bones of `pose_local_m` (UnrealEgo's 16 joints) give, off by a stated height's
// error. Each is left out when not asked for or when the truth lacks it.
struct LifterContextOptions {
  bool gravity = false;
  bool height = false;
  // RMS tilt error of the IMU's down (core/gravity.hpp tilted_down): our attitude filter's
  // through fast head turns (tests/core/test_attitude.cpp) is 1.85°.
  double tilt_error_deg = 2.0;
  // Standard deviation of a wearer's stated height against the height their legs imply.
  double height_error_m = 0.04;

  // Keys tilt_error_deg and height_error_m (the flags are the caller's). Errors name the key.
  void load_errors(ConfigReader& reader);
};
LifterContext lifter_context_from_truth(const std::vector<float>& down_left,
                                        const std::vector<float>& pose_local_m,
                                        const LifterContextOptions& options, std::mt19937_64& rng);

}  // namespace ego3dpose::model
