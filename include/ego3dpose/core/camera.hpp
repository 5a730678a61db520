#pragma once
// Fisheye camera models behind one interface (reference §3; DESIGN "Conventions").
//
// Frames and pixels:
// - 3D points are in the OpenCV camera frame: x right, y down, z forward along the optical axis.
// - Pixels are (u, v) = (column, row) with the centre of the top-left pixel at (0, 0).
//
// Thread contract: models are immutable after construction; every const method is safe to call
// from any number of threads.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose {

struct Projection {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  // In the model's field of view and inside the image. The pixel is computed either way (joints
  // outside the view still get coordinates, as in UnrealEgo's pts2d).
  bool valid = false;
};

// An axis-aligned affine map of pixel coordinates: u' = scale_u * u + offset_u (likewise v).
// Crop, resize and horizontal mirroring (scale_u < 0) are all of this form.
struct PixelTransform {
  double scale_u = 1.0;
  double scale_v = 1.0;
  double offset_u = 0.0;
  double offset_v = 0.0;

  Eigen::Vector2d apply(const Eigen::Vector2d& pixel) const {
    return {scale_u * pixel.x() + offset_u, scale_v * pixel.y() + offset_v};
  }
  // this ∘ first: apply `first`, then this.
  PixelTransform after(const PixelTransform& first) const;
};

class CameraModel {
 public:
  virtual ~CameraModel() = default;

  // "ocam" or "kannala_brandt".
  virtual std::string kind() const = 0;
  virtual Projection project(const Eigen::Vector3d& p_in_cam) const = 0;
  // Unit ray in the camera frame through the pixel.
  virtual Eigen::Vector3d unproject(const Eigen::Vector2d& pixel) const = 0;
  // The model of the image obtained by mapping every pixel through `t`, with the new size.
  virtual std::unique_ptr<CameraModel> transformed(const PixelTransform& t, int width,
                                                   int height) const = 0;
  virtual std::unique_ptr<CameraModel> clone() const = 0;
  // One line with the model's kind, size and main parameters, for logs.
  virtual std::string describe() const = 0;

  int width() const { return width_; }
  int height() const { return height_; }
  // Where the optical axis meets the image.
  Eigen::Vector2d principal_point() const { return project_axis(); }
  // Largest angle between a ray and the optical axis that the model maps (radians).
  double max_incidence_angle() const { return max_incidence_angle_; }
  // Radius of the image circle in pixels (0 when unknown); pixels outside it are black.
  double image_circle_radius() const { return image_circle_radius_; }

 protected:
  CameraModel(int width, int height, double max_incidence_angle, double image_circle_radius)
      : width_(width),
        height_(height),
        max_incidence_angle_(max_incidence_angle),
        image_circle_radius_(image_circle_radius) {}
  CameraModel(const CameraModel&) = default;
  CameraModel& operator=(const CameraModel&) = default;

  virtual Eigen::Vector2d project_axis() const = 0;
  bool in_image(const Eigen::Vector2d& pixel) const;

  int width_;
  int height_;
  double max_incidence_angle_;
  double image_circle_radius_;
};

// Scaramuzza / OCamCalib omnidirectional model (reference §3).
//
// A camera-frame point is first taken into OCam's axes (z backward: points in front have z < 0),
// then ρ(θ) maps the elevation θ = atan(z / ‖(x, y)‖) to a radius, and a 2×2 affine matrix plus
// a centre map the result to pixels. Two conventions fix the axes and pixel order:
// - kUnrealEgo: the released Ego3DPose code for UnrealEgo (pre-step (X, −Y, −Z), y-flip after the
//   affine step). The golden vectors of reference §3.2 hold for it.
// - kOCamCalib: the OCamCalib toolbox's own frame (x along rows, y along columns, z backward;
//   centre given as row, column), used by EgoCap's calibration files.
class OcamCamera final : public CameraModel {
 public:
  enum class Convention { kUnrealEgo, kOCamCalib };
  // Which element of UnrealEgo's `image_center` pair is the horizontal (u) centre.
  // kCode: Ego3DPose's code (u centre = image_center[1]); the default, so that our 2D labels
  //        agree with the released code's to the last digit (a 0.245 px swap otherwise).
  // kReadme: UnrealEgo's README ([width, height], u centre = image_center[0]).
  enum class CenterOrder { kCode, kReadme };

  struct Params {
    int width = 0;
    int height = 0;
    std::vector<double> poly_cam2world;  // a0..aN in powers of r (may be empty)
    std::vector<double> poly_world2cam;  // b0..bM in powers of θ
    double center_u = 0.0;               // pixel centre of the distortion, already resolved
    double center_v = 0.0;
    double c = 1.0, d = 0.0, e = 0.0;  // OCam affine parameters
    Convention convention = Convention::kUnrealEgo;
    double image_circle_radius = 0.0;
    // Off-axis angle limit (radians); 0 derives it from the image circle, else π/2.
    double max_incidence_angle = 0.0;
  };

  explicit OcamCamera(const Params& params);

  std::string kind() const override { return "ocam"; }
  Projection project(const Eigen::Vector3d& p_in_cam) const override;
  Eigen::Vector3d unproject(const Eigen::Vector2d& pixel) const override;
  std::unique_ptr<CameraModel> transformed(const PixelTransform& t, int width,
                                           int height) const override;
  std::unique_ptr<CameraModel> clone() const override;
  std::string describe() const override;

  // The calibration as loaded; after transformed(), the pixel map applied on top of it.
  const Params& params() const { return params_; }
  const PixelTransform& pixel_transform() const { return pixel_transform_; }

 private:
  Eigen::Vector2d project_axis() const override { return offset_; }
  // ρ(θ) from the world-to-camera polynomial.
  double rho(double theta) const;
  double drho(double theta) const;

  Params params_;
  Eigen::Matrix3d ocam_from_cv_;     // signed permutation, per convention
  Eigen::Matrix2d pixel_from_ocam_;  // affine step (with the y-flip, transforms folded in)
  Eigen::Vector2d offset_;
  Eigen::Matrix2d ocam_from_pixel_;  // its inverse
  PixelTransform pixel_transform_;
};

// Kannala–Brandt equidistant model with OpenCV's cv::fisheye parameters:
// θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸), u = fx (x_d + α y_d) + cx, v = fy y_d + cy.
// Unlike cv::fisheye it also maps rays beyond 90° (θ from atan2), as a > 180° lens needs.
class KannalaBrandtCamera final : public CameraModel {
 public:
  struct Params {
    int width = 0;
    int height = 0;
    double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
    double skew = 0.0;  // cv::fisheye's alpha
    double k1 = 0.0, k2 = 0.0, k3 = 0.0, k4 = 0.0;
    double image_circle_radius = 0.0;
    double max_incidence_angle = 0.0;  // radians; 0 derives it from the image circle, else 95°
  };

  explicit KannalaBrandtCamera(const Params& params);

  std::string kind() const override { return "kannala_brandt"; }
  Projection project(const Eigen::Vector3d& p_in_cam) const override;
  Eigen::Vector3d unproject(const Eigen::Vector2d& pixel) const override;
  std::unique_ptr<CameraModel> transformed(const PixelTransform& t, int width,
                                           int height) const override;
  std::unique_ptr<CameraModel> clone() const override;
  std::string describe() const override;

  const Params& params() const { return params_; }

 private:
  Eigen::Vector2d project_axis() const override { return offset_; }
  double distort(double theta) const;
  double ddistort(double theta) const;

  Params params_;
  Eigen::Matrix2d pixel_from_normalized_;
  Eigen::Vector2d offset_;
  Eigen::Matrix2d normalized_from_pixel_;
};

// A calibration value no real camera has: a non-finite number, a non-positive size or focal
// length, a principal point or image circle far outside the image, an angle beyond 180°. `key`
// is the inline rig file's name for the value (fx, cx, k, image_circle_radius, ...); every
// calibration reader maps it to its own field and names file, line and key.
struct CameraParameterProblem {
  std::string key;
  std::string problem;
};
std::optional<CameraParameterProblem> camera_parameter_problem(
    const KannalaBrandtCamera::Params& p);
std::optional<CameraParameterProblem> camera_parameter_problem(const OcamCamera::Params& p);

}  // namespace ego3dpose
