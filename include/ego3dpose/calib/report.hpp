#pragma once
// What a person calibrating needs to see: which parts of each image circle the target has
// covered (live, as text), and a final picture of every corner's fit.
//
// Thread contract: CoverageMap is thread-bound; the free functions are pure.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/calib/stereo_calibration.hpp>

namespace ego3dpose::calib {

// A grid of cells over one camera's image; cells outside the image circle do not count.
class CoverageMap {
 public:
  CoverageMap(const CameraImageInfo& image, int columns = 24, int rows = 12);

  // Marks the cells the observation's corners fall in; returns how many were new.
  int add(const TargetObservation& observation);
  // How many cells this observation would add, without adding them.
  int would_add(const TargetObservation& observation) const;
  // Covered cells / cells inside the image circle.
  double fraction() const;
  // One string per grid row: '#' covered, '.' inside the circle, ' ' outside.
  std::vector<std::string> rows() const;

 private:
  int cell_of(double u, double v) const;

  CameraImageInfo image_;
  int columns_;
  int rows_;
  std::vector<char> inside_;
  std::vector<char> covered_;
};

// Two coverage maps side by side under a heading, for a terminal.
std::string coverage_text(const CoverageMap& left, const CoverageMap& right);

// The calibration's report picture (BGR): per camera, the brightest of its images dimmed, every
// corner of the views used in the fit coloured by its error under the calibrated model (green
// < 0.5 px, yellow < 1 px, red beyond: the corners the fit dropped are red), the image circle,
// and a caption with the RMS and view counts.
cv::Mat draw_calibration_report(const CalibrationTarget& target,
                                const std::vector<StereoView>& views,
                                const StereoCalibration& calibration,
                                const cv::Mat& left_background, const cv::Mat& right_background);

// A text table: per view, each camera's corners, RMS and whether (or why not) it was used; then
// both cameras and the extrinsic.
std::string calibration_summary(const StereoCalibration& calibration);

}  // namespace ego3dpose::calib
