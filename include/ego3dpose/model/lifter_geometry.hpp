#pragma once
// The camera geometry the geometric lifter works in (docs/model.md "Geometric lifting"): a table
// of unit rays over each view's S×S network input, and the right camera's centre, all in the
// left camera's frame. The lifter's checkpoint holds the table, so a model knows the rig it was
// trained for and inference needs no camera code. Torch-free.
//
// Thread contract: plain values; safe to copy and read from any thread.

#include <array>
#include <vector>

#include <Eigen/Geometry>

namespace ego3dpose {
class CameraModel;
}

namespace ego3dpose::model {

struct LifterGeometry {
  int image_size = 0;  // S: the input images the cameras describe
  int grid = 0;        // samples per side; sample g sits at pixel −0.5 + g·S/(grid − 1)
  // Per view: [grid (v)][grid (u)][3] unit rays in the left camera's frame (OpenCV axes).
  std::array<std::vector<float>, 2> rays;
  // The right camera's centre in the left camera's frame, metres.
  Eigen::Vector3f right_origin_m = Eigen::Vector3f::Zero();

  // From the models of the two network inputs (the preprocessed S×S views). Pixels outside a
  // view's image circle take the ray of the nearest point on the circle.
  static LifterGeometry from_cameras(const CameraModel& left_input, const CameraModel& right_input,
                                     const Eigen::Isometry3d& T_left_from_right, int grid);

  // Ray through a pixel of a view, bilinear in the table and renormalised (what the network
  // computes, in plain C++ for tests and tools).
  Eigen::Vector3f ray(int view, const Eigen::Vector2f& pixel) const;
  // Largest angle (radians) between this table's rays and `other`'s (π when the tables differ in
  // size): how far a serving rig's cameras are from the trained ones.
  double max_ray_angle(const LifterGeometry& other) const;
  // How far the rig is from its own mirror image, which mirror averaging assumes: the largest
  // angle (radians) between a right-view ray and the left view's ray at the mirrored pixel
  // (u → S − 1 − u) reflected through the plane that bisects the baseline. 0 for two equal
  // cameras mirrored about the head's mid-plane; π without a baseline.
  double mirror_asymmetry() const;
};

}  // namespace ego3dpose::model
