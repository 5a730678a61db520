#pragma once
// Stereo fisheye calibration from views of a calibration target.
//
// Each camera is first calibrated alone with OpenCV's fisheye module (Kannala–Brandt, whose
// projection stops at 90° off the axis); then both cameras' intrinsics, the transform between
// them and every view's target pose are refined together by Levenberg–Marquardt through our own
// KannalaBrandtCamera, which maps rays beyond 90°, so corners at the rim of a > 180° lens count
// with their true geometry. Views that fit much worse than the rest are rejected and the fit is
// repeated without them.
//
// Thread contract: free functions, no shared state.

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include <ego3dpose/calib/target.hpp>
#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/rig.hpp>

namespace ego3dpose::calib {

// Calibration cannot proceed (too few usable views, mismatched images); the message says what to
// do about it.
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One stereo view: the target as each camera saw it (an empty observation when not found).
struct StereoView {
  std::string name;  // e.g. the image file's name, for reports
  TargetObservation left;
  TargetObservation right;
};

struct CameraImageInfo {
  int width = 0;
  int height = 0;
  // Where the lens's image circle is; radius 0 means the image has no black surround.
  Eigen::Vector2d circle_centre = Eigen::Vector2d::Zero();
  double circle_radius = 0.0;
};

struct StereoCalibrationOptions {
  int min_stereo_views = 6;  // views with the target in both images
  int min_corners = 8;       // an observation with fewer corners is not used
  // A view is rejected when its RMS reprojection error exceeds both this and 3× the median.
  double max_view_rms_px = 1.0;
  // A corner is dropped when its error exceeds both this and 5× the median corner error (a
  // detector that snapped to the wrong edge, a marker read wrongly).
  double max_corner_error_px = 1.0;
  int max_iterations = 100;
};

// How one camera's observation of one view was used.
struct ObservationReport {
  int corners = 0;
  int outlier_corners = 0;  // dropped from the fit
  double rms_px = 0.0;      // after the final fit; also filled for rejected views
  bool used = false;
  std::string reason;  // why not used: "target not found", "12 corners, fewer than 8", ...
};

struct ViewReport {
  std::string name;
  ObservationReport left;
  ObservationReport right;
};

struct StereoCalibration {
  KannalaBrandtCamera::Params left;
  KannalaBrandtCamera::Params right;
  Eigen::Isometry3d T_left_from_right = Eigen::Isometry3d::Identity();
  // Target poses in the left camera's frame, per view (std::nullopt for unused views).
  std::vector<std::optional<Eigen::Isometry3d>> T_left_from_target;
  double left_rms_px = 0.0;
  double right_rms_px = 0.0;
  double rms_px = 0.0;  // over every used corner of both cameras
  int stereo_views_used = 0;
  std::vector<ViewReport> views;  // in input order
};

// Calibrates the rig. Throws CalibrationError when too few views are usable (naming how many
// were found and why the others were not), or when the fit does not converge.
StereoCalibration calibrate_stereo(const CalibrationTarget& target,
                                   const std::vector<StereoView>& views,
                                   const CameraImageInfo& left_image,
                                   const CameraImageInfo& right_image,
                                   const StereoCalibrationOptions& options = {});

// The rig file for a calibration. The device frame is the midpoint between the cameras with the
// left camera's axes turned by `pitch_deg` about its x axis (the frame's z then points where the
// wearer looks when the cameras are pitched down by that angle; DESIGN "Conventions").
StereoRig rig_from_calibration(const StereoCalibration& calibration, const std::string& name,
                               double pitch_deg);

// Where the image circle of a fisheye lens lies, from the brightest value every pixel reached
// over several frames (pixels outside the circle stay black). Radius 0 when the image has no
// black surround (the circle is cut by the image's edges).
CameraImageInfo estimate_image_circle(const std::vector<cv::Mat>& frames);

}  // namespace ego3dpose::calib
