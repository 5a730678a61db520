#pragma once
// Printed calibration targets: a checkerboard or a ChArUco board, their printable image, the
// 3D position of every corner, and corner detection in a (fisheye) image.
//
// Corners are numbered the same way for both kinds: the inner corner in square row r, column c
// (counted from the top-left of the printed image, both from 0) has id r·(columns − 1) + c and
// lies at ((c + 1)·s, (r + 1)·s, 0) metres in the target frame (x right along the print, y down,
// z into the board), s being the square side. The top-left square is black.
//
// Thread contract: a CalibrationTarget is immutable after construction; detect() is safe to call
// from several threads at once.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace ego3dpose::calib {

struct TargetSpec {
  enum class Kind { kCheckerboard, kCharuco };
  Kind kind = Kind::kCheckerboard;
  int columns = 10;                        // squares across
  int rows = 7;                            // squares down
  double square_m = 0.025;                 // side of one square as printed
  double marker_m = 0.018;                 // ChArUco: side of one marker
  std::string dictionary = "DICT_4X4_50";  // ChArUco: OpenCV's predefined dictionary name
};

// "checkerboard" or "charuco"; parse_target_kind throws std::invalid_argument on anything else.
std::string target_kind_name(TargetSpec::Kind kind);
TargetSpec::Kind parse_target_kind(const std::string& name);

// Corners of one target found in one image.
struct TargetObservation {
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> pixels;
  size_t size() const { return ids.size(); }
};

class CalibrationTarget {
 public:
  // Throws std::invalid_argument naming the bad value (too few squares, a square board, whose
  // checkerboard orientation would be ambiguous, a marker larger than its square, an unknown
  // dictionary, or a dictionary too small for the board).
  explicit CalibrationTarget(const TargetSpec& spec);
  ~CalibrationTarget();
  CalibrationTarget(CalibrationTarget&&) noexcept;
  CalibrationTarget& operator=(CalibrationTarget&&) noexcept;

  const TargetSpec& spec() const { return spec_; }
  int corner_count() const { return (spec_.columns - 1) * (spec_.rows - 1); }
  Eigen::Vector3d corner_in_target(int id) const;
  double width_m() const { return spec_.columns * spec_.square_m; }
  double height_m() const { return spec_.rows * spec_.square_m; }
  // "checkerboard 10x7 squares of 25.0 mm" and the like, for logs and reports.
  std::string describe() const;

  // The target as printed, CV_8UC1, `pixels_per_square` per square, inside a white margin of
  // `margin_squares` squares (detectors need a light border round the pattern): the corner of
  // pixel (m, m), m = margin_squares · pixels_per_square, is the target frame's origin.
  cv::Mat draw(int pixels_per_square, int margin_squares = 0) const;

  // Finds the target in a grey (CV_8UC1) or BGR image. A checkerboard is found whole or not at
  // all; a ChArUco board may be partly visible. An empty observation when nothing is found.
  TargetObservation detect(const cv::Mat& image) const;

 private:
  TargetObservation detect_checkerboard(const cv::Mat& grey) const;
  TargetObservation detect_charuco(const cv::Mat& grey) const;

  TargetSpec spec_;
  struct Charuco;
  std::unique_ptr<Charuco> charuco_;
};

}  // namespace ego3dpose::calib
