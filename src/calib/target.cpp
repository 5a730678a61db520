#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/calib/target.hpp>

namespace ego3dpose::calib {
namespace {

// OpenCV's predefined dictionaries by name (cv::aruco::PREDEFINED_DICTIONARY_NAME).
constexpr std::array<std::pair<const char*, int>, 21> kDictionaries{{
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
    {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
    {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
    {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
    {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
}};

cv::Mat to_grey(const cv::Mat& image) {
  if (image.empty()) throw std::invalid_argument("calibration target: empty image");
  if (image.type() == CV_8UC1) return image;
  cv::Mat grey;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    return grey;
  }
  throw std::invalid_argument("calibration target: images must be 8-bit grey or BGR");
}

// Mean intensity in a small window around a (sub-pixel) point, or -1 outside the image.
double sample(const cv::Mat& grey, const Eigen::Vector2d& p) {
  const int u = static_cast<int>(std::lround(p.x()));
  const int v = static_cast<int>(std::lround(p.y()));
  if (u < 1 || v < 1 || u >= grey.cols - 1 || v >= grey.rows - 1) return -1.0;
  return cv::mean(grey(cv::Rect(u - 1, v - 1, 3, 3)))[0];
}

}  // namespace

std::string target_kind_name(TargetSpec::Kind kind) {
  return kind == TargetSpec::Kind::kCharuco ? "charuco" : "checkerboard";
}

TargetSpec::Kind parse_target_kind(const std::string& name) {
  if (name == "checkerboard") return TargetSpec::Kind::kCheckerboard;
  if (name == "charuco") return TargetSpec::Kind::kCharuco;
  throw std::invalid_argument("unknown calibration target '" + name +
                              "' (expected checkerboard or charuco)");
}

struct CalibrationTarget::Charuco {
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::CharucoBoard> board;
  cv::Ptr<cv::aruco::DetectorParameters> parameters;
};

CalibrationTarget::CalibrationTarget(const TargetSpec& spec) : spec_(spec) {
  if (spec.columns < 3 || spec.rows < 3 || spec.columns > 64 || spec.rows > 64) {
    throw std::invalid_argument(
        fmt::format("calibration target: {}x{} squares; each side needs 3 to 64 squares",
                    spec.columns, spec.rows));
  }
  if (!(spec.square_m > 0.0) || !std::isfinite(spec.square_m)) {
    throw std::invalid_argument("calibration target: the square side must be above 0 metres");
  }
  if (spec.kind == TargetSpec::Kind::kCheckerboard) {
    // A square board looks the same turned by 90°, so its corner numbering would be ambiguous.
    if (spec.columns == spec.rows) {
      throw std::invalid_argument(fmt::format(
          "calibration target: a {}x{} checkerboard is square, so its orientation is ambiguous; "
          "use different numbers of columns and rows",
          spec.columns, spec.rows));
    }
    return;
  }
  if (!(spec.marker_m > 0.0) || spec.marker_m >= spec.square_m) {
    throw std::invalid_argument(
        fmt::format("calibration target: a ChArUco marker of {} mm must be above 0 and smaller "
                    "than its square ({} mm)",
                    spec.marker_m * 1e3, spec.square_m * 1e3));
  }
  int dictionary_id = -1;
  for (const auto& [name, id] : kDictionaries) {
    if (spec.dictionary == name) dictionary_id = id;
  }
  if (dictionary_id < 0) {
    throw std::invalid_argument("calibration target: unknown ArUco dictionary '" + spec.dictionary +
                                "' (e.g. DICT_4X4_50, DICT_5X5_100)");
  }
  charuco_ = std::make_unique<Charuco>();
  charuco_->dictionary = cv::aruco::getPredefinedDictionary(dictionary_id);
  const int markers = spec.columns * spec.rows / 2;
  if (charuco_->dictionary->bytesList.rows < markers) {
    throw std::invalid_argument(fmt::format(
        "calibration target: a {}x{} ChArUco board needs {} markers but {} has {}", spec.columns,
        spec.rows, markers, spec.dictionary, charuco_->dictionary->bytesList.rows));
  }
  charuco_->board =
      cv::aruco::CharucoBoard::create(spec.columns, spec.rows, static_cast<float>(spec.square_m),
                                      static_cast<float>(spec.marker_m), charuco_->dictionary);
  charuco_->parameters = cv::aruco::DetectorParameters::create();
  charuco_->parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
}

CalibrationTarget::~CalibrationTarget() = default;
CalibrationTarget::CalibrationTarget(CalibrationTarget&&) noexcept = default;
CalibrationTarget& CalibrationTarget::operator=(CalibrationTarget&&) noexcept = default;

Eigen::Vector3d CalibrationTarget::corner_in_target(int id) const {
  const int per_row = spec_.columns - 1;
  return {(id % per_row + 1) * spec_.square_m, (id / per_row + 1) * spec_.square_m, 0.0};
}

std::string CalibrationTarget::describe() const {
  std::string text = fmt::format("{} {}x{} squares of {:.1f} mm", target_kind_name(spec_.kind),
                                 spec_.columns, spec_.rows, spec_.square_m * 1e3);
  if (spec_.kind == TargetSpec::Kind::kCharuco) {
    text += fmt::format(", markers {:.1f} mm from {}", spec_.marker_m * 1e3, spec_.dictionary);
  }
  return text;
}

cv::Mat CalibrationTarget::draw(int pixels_per_square, int margin_squares) const {
  if (pixels_per_square < 8 || margin_squares < 0) {
    throw std::invalid_argument(
        "calibration target: draw at 8 pixels per square or more, with a margin of 0 or more");
  }
  const cv::Size size(spec_.columns * pixels_per_square, spec_.rows * pixels_per_square);
  const int margin = margin_squares * pixels_per_square;
  cv::Mat image(size.height + 2 * margin, size.width + 2 * margin, CV_8UC1, cv::Scalar(255));
  cv::Mat pattern = image(cv::Rect(margin, margin, size.width, size.height));
  if (charuco_) {
    cv::Mat drawn;
    charuco_->board->draw(size, drawn, 0, 1);
    drawn.copyTo(pattern);
    return image;
  }
  for (int r = 0; r < spec_.rows; ++r) {
    for (int c = 0; c < spec_.columns; ++c) {
      pattern(cv::Rect(c * pixels_per_square, r * pixels_per_square, pixels_per_square,
                       pixels_per_square))
          .setTo((r + c) % 2 == 0 ? 0 : 255);
    }
  }
  return image;
}

TargetObservation CalibrationTarget::detect(const cv::Mat& image) const {
  const cv::Mat grey = to_grey(image);
  return charuco_ ? detect_charuco(grey) : detect_checkerboard(grey);
}

TargetObservation CalibrationTarget::detect_checkerboard(const cv::Mat& grey) const {
  const int per_row = spec_.columns - 1;
  const int per_column = spec_.rows - 1;
  std::vector<cv::Point2f> corners;
  // The sector-based detector copes with fisheye distortion and is accurate without a separate
  // sub-pixel step; the classic one is the fallback for blurred or low-contrast views.
  bool found = cv::findChessboardCornersSB(grey, cv::Size(per_row, per_column), corners,
                                           cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
  if (!found) {
    found = cv::findChessboardCorners(
        grey, cv::Size(per_row, per_column), corners,
        cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FILTER_QUADS);
    if (found) {
      cv::cornerSubPix(grey, corners, cv::Size(5, 5), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 1e-3));
    }
  }
  TargetObservation out;
  if (!found || static_cast<int>(corners.size()) != per_row * per_column) return out;

  // The detectors may number the grid from any of its four corners. Put it into the target's
  // numbering: the grid's x and y steps must turn the same way as the image's (the board is seen
  // from its printed side), and the square diagonally outside corner 0 must be the black one.
  std::vector<Eigen::Vector2d> grid(corners.size());
  for (size_t i = 0; i < corners.size(); ++i)
    grid[i] = {corners[i].x, corners[i].y};
  auto at = [&](int c, int r) -> Eigen::Vector2d& {
    return grid[static_cast<size_t>(r * per_row + c)];
  };
  const Eigen::Vector2d step_x = at(1, 0) - at(0, 0);
  const Eigen::Vector2d step_y = at(0, 1) - at(0, 0);
  if (step_x.x() * step_y.y() - step_x.y() * step_y.x() < 0.0) {
    for (int r = 0; r < per_column; ++r) {
      for (int c = 0; c < per_row / 2; ++c)
        std::swap(at(c, r), at(per_row - 1 - c, r));
    }
  }
  const Eigen::Vector2d origin = at(0, 0);
  const Eigen::Vector2d first_square = origin + 0.5 * (origin - at(1, 1));
  const Eigen::Vector2d next_square = 0.5 * (origin + at(1, 0)) + 0.5 * (origin - at(0, 1));
  const double first = sample(grey, first_square);
  const double next = sample(grey, next_square);
  if (first >= 0.0 && next >= 0.0 && first > next) std::reverse(grid.begin(), grid.end());

  out.ids.resize(grid.size());
  for (size_t i = 0; i < grid.size(); ++i)
    out.ids[i] = static_cast<int>(i);
  out.pixels = std::move(grid);
  return out;
}

TargetObservation CalibrationTarget::detect_charuco(const cv::Mat& grey) const {
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(grey, charuco_->dictionary, marker_corners, marker_ids,
                           charuco_->parameters);
  TargetObservation out;
  if (marker_ids.empty()) return out;
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  // Without camera parameters OpenCV interpolates each corner from its neighbouring markers'
  // local homographies, which holds under fisheye distortion, then refines it on the image.
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, grey, charuco_->board, corners,
                                       ids);
  // OpenCV's own refinement leaves a bias of about 0.3 px (measured on rendered boards, where
  // the truth is known), so each corner is refined again in a window that stays within the
  // white gap between its squares and the markers: 12 % of the distance to its nearest
  // neighbouring corner, which is the local size of one square.
  for (size_t i = 0; i < corners.size(); ++i) {
    double nearest = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < corners.size(); ++j) {
      if (j != i)
        nearest = std::min(nearest, static_cast<double>(cv::norm(corners[i] - corners[j])));
    }
    if (!std::isfinite(nearest)) continue;
    const int half = std::clamp(static_cast<int>(std::lround(0.12 * nearest)), 2, 8);
    std::vector<cv::Point2f> one{corners[i]};
    cv::cornerSubPix(grey, one, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-4));
    // A refinement that wanders off (a marker edge took over) keeps OpenCV's estimate.
    if (cv::norm(one[0] - corners[i]) < 0.25 * nearest) corners[i] = one[0];
  }
  // OpenCV numbers ChArUco corners as this file's header does (row by row from the top left).
  for (size_t i = 0; i < ids.size(); ++i) {
    out.ids.push_back(ids[i]);
    out.pixels.emplace_back(corners[i].x, corners[i].y);
  }
  return out;
}

}  // namespace ego3dpose::calib
