#pragma once
// EgoCap-style preprocessing, the one function training and serving share (DESIGN "Data flow"):
// crop a square as tall as the image, centred on the camera's horizontal focal centre (black
// where it leaves the image; square images are not cropped), resize to S×S, optionally mirror,
// convert to RGB and ImageNet-normalise into a caller-owned NCHW float buffer.
//
// Pixel convention: the centre of the top-left pixel is (0, 0), so resizing by a factor f maps
// u to f·(u + 0.5) − 0.5 (what cv::resize's area and linear filters sample).

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/camera.hpp>

namespace YAML {
class Node;
}

namespace ego3dpose {
class ConfigReader;
struct StereoRig;
}  // namespace ego3dpose

namespace ego3dpose::preproc {

enum class Interpolation {
  kArea,   // box filter: anti-aliased, like PIL's resize (our default)
  kLinear  // bilinear without anti-aliasing (EgoTAP's torch resize, align_corners false)
};

enum class ChannelOrder { kBgr, kRgb };

struct PreprocConfig {
  int output_size = 256;
  Interpolation interpolation = Interpolation::kArea;
  std::array<float, 3> mean{0.485f, 0.456f, 0.406f};  // ImageNet, RGB
  std::array<float, 3> std{0.229f, 0.224f, 0.225f};
  bool flip_left = false;  // mirror an eye horizontally (a camera mounted mirrored)
  bool flip_right = false;

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

// Where the crop lies in the source image and how source pixels map to output pixels.
struct CropPlan {
  int source_width = 0;
  int source_height = 0;
  cv::Rect crop;  // in source pixels; may extend past the image (filled black)
  int output_size = 0;
  bool flip = false;
  PixelTransform source_to_output;
};

CropPlan plan_egocap_crop(const CameraModel& camera, int output_size, bool flip);

enum class Status { kOk, kEmpty, kWrongSize, kWrongType };
// A message naming the problem and the sizes involved, for logs.
std::string describe(Status status, const cv::Mat& image, const CropPlan& plan);

// One eye's preprocessing.
// Thread contract: thread-bound (owns scratch images, reused so a frame allocates nothing).
class ViewPreprocessor {
 public:
  ViewPreprocessor(const CropPlan& plan, const PreprocConfig& config);

  // `image` is 8-bit BGR/RGB (CV_8UC3) or grey (CV_8UC1) at the plan's source size; writes
  // 3×S×S floats (RGB planes) to `out_chw`.
  Status run(const cv::Mat& image, ChannelOrder order, float* out_chw);

  const CropPlan& plan() const { return plan_; }
  const PreprocConfig& config() const { return config_; }
  // The camera model of the output image, given the model of the source image.
  std::unique_ptr<CameraModel> output_camera(const CameraModel& source) const;

 private:
  static constexpr int kMaxBoxFactor = 16;
  void box_downsample(const cv::Mat& square, int factor, const int* offsets, float* const* planes);

  CropPlan plan_;
  PreprocConfig config_;
  std::array<float, 3> scale_{};  // per RGB channel: 1 / (255 · std)
  std::array<float, 3> bias_{};   // −mean / std
  cv::Mat padded_;
  cv::Mat resized_;
  std::vector<uint16_t> row_sums_;
};

// The inverse of the normalisation: the S×S 8-bit BGR image that `chw` (one view's 3×S×S
// floats, as run() writes them) holds, e.g. to show what the network saw. `out` is reused when
// it already has that size.
void view_to_image(const float* chw, int size, const PreprocConfig& config, cv::Mat& out);

// Both eyes of a rig: 2×3×S×S floats, left then right.
// Thread contract: thread-bound.
class StereoPreprocessor {
 public:
  StereoPreprocessor(const StereoRig& rig, const PreprocConfig& config);

  // On failure `failed_eye` (if given) is set to the eye that failed: 0 left, 1 right.
  Status run(const cv::Mat& left, const cv::Mat& right, ChannelOrder order, float* out,
             int* failed_eye = nullptr);

  size_t floats_per_view() const;
  size_t output_floats() const { return 2 * floats_per_view(); }
  const ViewPreprocessor& view(int eye) const { return eye == 0 ? left_ : right_; }
  // Camera models of the preprocessed images (0 = left, 1 = right).
  const CameraModel& output_camera(int eye) const;

 private:
  ViewPreprocessor left_;
  ViewPreprocessor right_;
  std::unique_ptr<CameraModel> left_camera_;
  std::unique_ptr<CameraModel> right_camera_;
};

}  // namespace ego3dpose::preproc
