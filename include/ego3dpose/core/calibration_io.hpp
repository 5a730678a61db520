#pragma once
// Readers for the calibration formats users bring. Each throws CalibrationError with the file
// name and the field that is wrong.

#include <memory>
#include <stdexcept>
#include <string>

#include <ego3dpose/core/camera.hpp>

namespace ego3dpose {

class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct OcamLoadOptions {
  OcamCamera::CenterOrder center_order = OcamCamera::CenterOrder::kCode;
};

// UnrealEgo's fisheye calibration JSON (name, size, image_center, polynomialC2W, polynomialW2C,
// affine, imageCircleRadius; reference §3.1). `name` "unreal_ego_pose" selects UnrealEgo's axis
// convention; any other name the plain OCamCalib one.
std::unique_ptr<OcamCamera> load_unrealego_calibration(const std::string& path,
                                                       const OcamLoadOptions& options = {});

// OCamCalib's calib_results.txt (EgoCap ships these; reference §9): C2W polynomial, W2C
// polynomial, centre (row, column), affine c d e, size (height, width).
std::unique_ptr<OcamCamera> load_ocamcalib_txt(const std::string& path);

// OpenCV FileStorage YAML from cv::fisheye::calibrate: camera_matrix (or K), distortion
// coefficients (D, 4 values), image_width and image_height.
std::unique_ptr<KannalaBrandtCamera> load_opencv_fisheye_yaml(const std::string& path);

}  // namespace ego3dpose
