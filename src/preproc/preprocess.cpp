#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace ego3dpose::preproc {

void PreprocConfig::load(ConfigReader& reader) {
  reader.get("output_size", output_size);
  reader.check(output_size >= 16 && output_size <= 4096, "output_size",
               "must be between 16 and 4096 pixels");
  std::string interp = interpolation == Interpolation::kArea ? "area" : "linear";
  reader.get("interpolation", interp);
  if (interp == "area") {
    interpolation = Interpolation::kArea;
  } else if (interp == "linear") {
    interpolation = Interpolation::kLinear;
  } else {
    reader.fail("interpolation", "must be area or linear, got '" + interp + "'");
  }
  reader.get("mean", mean);
  reader.get("std", std);
  for (float s : std)
    reader.check(s > 0.0f, "std", "must be positive");
  reader.get("flip_left", flip_left);
  reader.get("flip_right", flip_right);
}

YAML::Node PreprocConfig::to_yaml() const {
  YAML::Node node;
  node["output_size"] = output_size;
  node["interpolation"] = interpolation == Interpolation::kArea ? "area" : "linear";
  for (size_t c = 0; c < 3; ++c) {
    // As short decimals: a float printed at full precision reads 0.485000014.
    node["mean"].push_back(fmt::format("{:g}", mean[c]));
    node["std"].push_back(fmt::format("{:g}", std[c]));
  }
  node["flip_left"] = flip_left;
  node["flip_right"] = flip_right;
  return node;
}

CropPlan plan_egocap_crop(const CameraModel& camera, int output_size, bool flip) {
  if (output_size <= 0) throw std::invalid_argument("preprocess: output size must be positive");
  CropPlan plan;
  plan.source_width = camera.width();
  plan.source_height = camera.height();
  plan.output_size = output_size;
  plan.flip = flip;
  const int side = camera.height();
  int x0 = 0;
  if (camera.width() != camera.height()) {
    // Column [⌊cx⌋ − side/2, ⌊cx⌋ + side/2), as EgoTAP's crop; our 2D labels use the same
    // offset (EgoTAP's shifted them by an even-rounded one, off by a pixel for odd ⌊cx⌋).
    x0 = static_cast<int>(std::floor(camera.principal_point().x())) - side / 2;
  }
  plan.crop = cv::Rect(x0, 0, side, side);
  const double f = static_cast<double>(output_size) / side;
  PixelTransform t;
  t.scale_u = f;
  t.scale_v = f;
  t.offset_u = f * (0.5 - x0) - 0.5;
  t.offset_v = f * 0.5 - 0.5;
  if (flip) {
    // u' = (S − 1) − u
    t.scale_u = -t.scale_u;
    t.offset_u = (output_size - 1) - t.offset_u;
  }
  plan.source_to_output = t;
  return plan;
}

std::string describe(Status status, const cv::Mat& image, const CropPlan& plan) {
  const std::string got = std::to_string(image.cols) + "x" + std::to_string(image.rows);
  const std::string want =
      std::to_string(plan.source_width) + "x" + std::to_string(plan.source_height);
  switch (status) {
    case Status::kOk:
      return "ok";
    case Status::kEmpty:
      return "empty image";
    case Status::kWrongSize:
      return "frame is " + got + ", the calibration is for " + want;
    case Status::kWrongType:
      return "frame has " + std::to_string(image.channels()) + " channels of depth " +
             std::to_string(image.depth()) + "; expected 8-bit colour or grey";
  }
  return "unknown status";
}

ViewPreprocessor::ViewPreprocessor(const CropPlan& plan, const PreprocConfig& config)
    : plan_(plan), config_(config) {
  for (size_t c = 0; c < 3; ++c) {
    scale_[c] = 1.0f / (255.0f * config.std[c]);
    bias_[c] = -config.mean[c] / config.std[c];
  }
}

void ViewPreprocessor::box_downsample(const cv::Mat& square, int factor, const int* offsets,
                                      float* const* planes) {
  // Exact k×k box average straight into normalised float planes: the same filter as
  // cv::INTER_AREA for an integer factor, without its intermediate 8-bit rounding, and about
  // twice as fast because it is fused with the conversion.
  const int s = plan_.output_size;
  const int channels = square.channels();
  const size_t row_values = static_cast<size_t>(square.cols) * static_cast<size_t>(channels);
  row_sums_.resize(row_values);
  const float inv_area = 1.0f / static_cast<float>(factor * factor);
  for (int y = 0; y < s; ++y) {
    // Vertical sums of the k source rows (uint16: k ≤ 16 keeps k²·255 in range).
    const uint8_t* first = square.ptr<uint8_t>(y * factor);
    for (size_t i = 0; i < row_values; ++i)
      row_sums_[i] = first[i];
    for (int dy = 1; dy < factor; ++dy) {
      const uint8_t* row = square.ptr<uint8_t>(y * factor + dy);
      for (size_t i = 0; i < row_values; ++i)
        row_sums_[i] = static_cast<uint16_t>(row_sums_[i] + row[i]);
    }
    const size_t base = static_cast<size_t>(y) * static_cast<size_t>(s);
    for (int c = 0; c < 3; ++c) {
      float* out = planes[c] + base;
      const float scale = scale_[static_cast<size_t>(c)] * inv_area;
      const float bias = bias_[static_cast<size_t>(c)];
      const uint16_t* in = row_sums_.data() + offsets[c];
      for (int x = 0; x < s; ++x) {
        const uint16_t* px = in + static_cast<size_t>(x) * static_cast<size_t>(factor * channels);
        int sum = 0;
        for (int dx = 0; dx < factor; ++dx)
          sum += px[dx * channels];
        out[plan_.flip ? s - 1 - x : x] = static_cast<float>(sum) * scale + bias;
      }
    }
  }
}

std::unique_ptr<CameraModel> ViewPreprocessor::output_camera(const CameraModel& source) const {
  return source.transformed(plan_.source_to_output, plan_.output_size, plan_.output_size);
}

Status ViewPreprocessor::run(const cv::Mat& image, ChannelOrder order, float* out_chw) {
  if (image.empty()) return Status::kEmpty;
  if (image.depth() != CV_8U || (image.channels() != 3 && image.channels() != 1)) {
    return Status::kWrongType;
  }
  if (image.cols != plan_.source_width || image.rows != plan_.source_height) {
    return Status::kWrongSize;
  }
  const cv::Rect bounds(0, 0, image.cols, image.rows);
  const cv::Rect inside = plan_.crop & bounds;
  cv::Mat square;
  if (inside == plan_.crop) {
    square = image(plan_.crop);  // a view: no copy
  } else {
    cv::copyMakeBorder(image(inside), padded_, inside.y - plan_.crop.y,
                       plan_.crop.br().y - inside.br().y, inside.x - plan_.crop.x,
                       plan_.crop.br().x - inside.br().x, cv::BORDER_CONSTANT, cv::Scalar::all(0));
    square = padded_;
  }
  const int s = plan_.output_size;
  const int channels = square.channels();
  // Offsets of R, G, B inside a source pixel.
  const int ri = channels == 1 ? 0 : (order == ChannelOrder::kBgr ? 2 : 0);
  const int gi = channels == 1 ? 0 : 1;
  const int bi = channels == 1 ? 0 : (order == ChannelOrder::kBgr ? 0 : 2);
  const size_t plane = static_cast<size_t>(s) * static_cast<size_t>(s);
  float* planes[3] = {out_chw, out_chw + plane, out_chw + 2 * plane};
  const int offsets[3] = {ri, gi, bi};

  const int factor = square.rows / s;
  if (config_.interpolation == Interpolation::kArea && factor * s == square.rows &&
      factor <= kMaxBoxFactor) {
    box_downsample(square, factor, offsets, planes);
    return Status::kOk;
  }
  const int filter =
      config_.interpolation == Interpolation::kArea ? cv::INTER_AREA : cv::INTER_LINEAR;
  cv::resize(square, resized_, cv::Size(s, s), 0, 0, filter);
  for (int y = 0; y < s; ++y) {
    const uint8_t* row = resized_.ptr<uint8_t>(y);
    const size_t base = static_cast<size_t>(y) * static_cast<size_t>(s);
    for (int c = 0; c < 3; ++c) {
      float* out = planes[c] + base;
      const uint8_t* in = row + offsets[c];
      const float scale = scale_[static_cast<size_t>(c)], bias = bias_[static_cast<size_t>(c)];
      for (int x = 0; x < s; ++x) {
        const int sx = plan_.flip ? s - 1 - x : x;
        out[x] = in[sx * channels] * scale + bias;
      }
    }
  }
  return Status::kOk;
}

void view_to_image(const float* chw, int size, const PreprocConfig& config, cv::Mat& out) {
  out.create(size, size, CV_8UC3);
  const size_t plane = static_cast<size_t>(size) * static_cast<size_t>(size);
  for (int y = 0; y < size; ++y) {
    uint8_t* row = out.ptr<uint8_t>(y);
    const size_t base = static_cast<size_t>(y) * static_cast<size_t>(size);
    for (size_t c = 0; c < 3; ++c) {  // RGB planes into BGR pixels
      const float* in = chw + c * plane + base;
      const float scale = 255.0f * config.std[c], bias = 255.0f * config.mean[c];
      for (int x = 0; x < size; ++x) {
        row[x * 3 + (2 - static_cast<int>(c))] = cv::saturate_cast<uint8_t>(in[x] * scale + bias);
      }
    }
  }
}

StereoPreprocessor::StereoPreprocessor(const StereoRig& rig, const PreprocConfig& config)
    : left_(plan_egocap_crop(*rig.left, config.output_size, config.flip_left), config),
      right_(plan_egocap_crop(*rig.right, config.output_size, config.flip_right), config),
      left_camera_(left_.output_camera(*rig.left)),
      right_camera_(right_.output_camera(*rig.right)) {}

size_t StereoPreprocessor::floats_per_view() const {
  const auto s = static_cast<size_t>(left_.plan().output_size);
  return 3 * s * s;
}

Status StereoPreprocessor::run(const cv::Mat& left, const cv::Mat& right, ChannelOrder order,
                               float* out, int* failed_eye) {
  Status s = left_.run(left, order, out);
  if (s != Status::kOk) {
    if (failed_eye) *failed_eye = 0;
    return s;
  }
  s = right_.run(right, order, out + floats_per_view());
  if (s != Status::kOk && failed_eye) *failed_eye = 1;
  return s;
}

const CameraModel& StereoPreprocessor::output_camera(int eye) const {
  return eye == 0 ? *left_camera_ : *right_camera_;
}

}  // namespace ego3dpose::preproc
