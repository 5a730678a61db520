#pragma once
// A printed planar target (a calibration board) seen through a camera model: the rendered
// views calibration is tested on, whose true camera is known.
//
// Thread contract: render_planar_target is a pure function, safe from several threads at once.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/rig.hpp>

namespace ego3dpose::sim {

struct PlanarTarget {
  cv::Mat texture;                // CV_8UC1, as printed
  double metres_per_pixel = 0.0;  // of the texture
  // The target frame's origin in texture pixels (the corner of pixel (0, 0) is (0, 0)): x along
  // the texture's columns, y along its rows, z into the print.
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();
};

// A target from its printed image: `pixels_per_square` per square of `square_m` metres, the
// pattern inside a margin of `margin_squares` squares (CalibrationTarget::draw's layout).
PlanarTarget printed_target(cv::Mat texture, double square_m, int pixels_per_square,
                            int margin_squares);

struct PlanarRenderOptions {
  int supersample = 3;       // samples per pixel along each axis (anti-aliasing)
  uint8_t background = 110;  // where rays miss the target
  uint8_t back_side = 80;    // the target seen from behind
  double noise_std = 0.0;    // Gaussian pixel noise, 0..255 scale
  uint64_t seed = 0;
};

// CV_8UC1 of the camera's size; black outside the image circle (and beyond the model's field of
// view).
cv::Mat render_planar_target(const CameraModel& camera, const Eigen::Isometry3d& T_cam_from_target,
                             const PlanarTarget& target, const PlanarRenderOptions& options = {});

// The target seen by both cameras of a rig: the left image with options.seed's noise, the right
// with options.seed + 1's.
std::array<cv::Mat, 2> render_planar_target_stereo(const StereoRig& rig,
                                                   const Eigen::Isometry3d& T_left_from_target,
                                                   const PlanarTarget& target,
                                                   PlanarRenderOptions options);

// Poses (camera from target) of a width × height target that a person waving a board in front of
// a camera would produce: the target's centre in directions spread evenly over the cap up to
// `max_angle_rad` off the optical axis, at distances in [min, max] metres, its face turned
// towards the camera give or take `max_tilt_rad`, turned in its plane at random. The same seed
// gives the same poses.
struct TargetPoseRange {
  double max_angle_rad = 1.2;
  double min_distance_m = 0.25;
  double max_distance_m = 0.5;
  double max_tilt_rad = 0.6;
};
std::vector<Eigen::Isometry3d> random_target_poses(int count, double width_m, double height_m,
                                                   const TargetPoseRange& range, uint64_t seed);

}  // namespace ego3dpose::sim
