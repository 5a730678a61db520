#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <Eigen/LU>

#include <ego3dpose/core/camera.hpp>

namespace ego3dpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Points closer than this to the optical axis (in the plane orthogonal to it) project to the
// principal point, as numpy.isclose does in the reference code.
constexpr double kAxisEpsilon = 1e-8;
constexpr int kNewtonIterations = 30;

double horner(const std::vector<double>& coefficients, double x) {
  double value = 0.0;
  for (auto it = coefficients.rbegin(); it != coefficients.rend(); ++it)
    value = value * x + *it;
  return value;
}

double horner_derivative(const std::vector<double>& coefficients, double x) {
  double value = 0.0;
  for (size_t i = coefficients.size(); i-- > 1;) {
    value = value * x + static_cast<double>(i) * coefficients[i];
  }
  return value;
}

void require_size(int width, int height, const char* model) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument(std::string(model) + ": image size must be positive, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  }
}

Eigen::Matrix2d checked_inverse(const Eigen::Matrix2d& m, const char* model) {
  if (std::abs(m.determinant()) < 1e-12) {
    throw std::invalid_argument(std::string(model) + ": the pixel affine matrix is singular");
  }
  return m.inverse();
}

}  // namespace

PixelTransform PixelTransform::after(const PixelTransform& first) const {
  return {scale_u * first.scale_u, scale_v * first.scale_v, scale_u * first.offset_u + offset_u,
          scale_v * first.offset_v + offset_v};
}

bool CameraModel::in_image(const Eigen::Vector2d& pixel) const {
  // Pixel centres are at integers, so the image covers [-0.5, size - 0.5).
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < width_ - 0.5 &&
         pixel.y() < height_ - 0.5;
}

// ---------------------------------------------------------------------------------------------
// OCam

OcamCamera::OcamCamera(const Params& params)
    : CameraModel(params.width, params.height, params.max_incidence_angle,
                  params.image_circle_radius),
      params_(params) {
  require_size(params.width, params.height, "ocam camera");
  if (params.poly_world2cam.empty()) {
    throw std::invalid_argument("ocam camera: the world-to-camera polynomial is empty");
  }
  const double c = params.c, d = params.d, e = params.e;
  if (params.convention == Convention::kUnrealEgo) {
    // Pre-step (X, −Y, −Z); u = c·a + d·b + xc; v = 2·yc − (e·a + b + yc) = yc − e·a − b.
    ocam_from_cv_ << 1, 0, 0, 0, -1, 0, 0, 0, -1;
    pixel_from_ocam_ << c, d, -e, -1;
  } else {
    // OCamCalib: x along rows, y along columns, z backward; (row, col) = (c·a + d·b + xc,
    // e·a + b + yc). Our pixel is (col, row).
    ocam_from_cv_ << 0, 1, 0, 1, 0, 0, 0, 0, -1;
    pixel_from_ocam_ << e, 1, c, d;
  }
  offset_ = {params.center_u, params.center_v};
  ocam_from_pixel_ = checked_inverse(pixel_from_ocam_, "ocam camera");

  if (max_incidence_angle_ <= 0.0) {
    max_incidence_angle_ = kPi / 2;
    if (image_circle_radius_ > 0.0) {
      // The off-axis angle α at which ρ reaches the image circle (ρ grows with α over a lens's
      // range); bisection because the polynomial is only trusted there.
      double lo = 0.0, hi = kPi * 0.75;
      if (rho(hi - kPi / 2) > image_circle_radius_) {
        for (int i = 0; i < 60; ++i) {
          const double mid = 0.5 * (lo + hi);
          (rho(mid - kPi / 2) < image_circle_radius_ ? lo : hi) = mid;
        }
        max_incidence_angle_ = lo;
      }
    }
  }
}

double OcamCamera::rho(double theta) const {
  return horner(params_.poly_world2cam, theta);
}
double OcamCamera::drho(double theta) const {
  return horner_derivative(params_.poly_world2cam, theta);
}

Projection OcamCamera::project(const Eigen::Vector3d& p_in_cam) const {
  const Eigen::Vector3d p = ocam_from_cv_ * p_in_cam;
  const double n = std::hypot(p.x(), p.y());
  Projection out;
  if (n <= kAxisEpsilon) {
    out.pixel = offset_;
    out.valid = p_in_cam.z() > 0.0 && in_image(out.pixel);
    return out;
  }
  const double theta = std::atan(p.z() / n);  // −π/2 on the axis in front, 0 at 90° off-axis
  const double r = rho(theta);
  const Eigen::Vector2d ab(p.x() * r / n, p.y() * r / n);
  out.pixel = pixel_from_ocam_ * ab + offset_;
  const double incidence = std::atan2(n, p_in_cam.z());
  out.valid = incidence <= max_incidence_angle_ && in_image(out.pixel);
  return out;
}

Eigen::Vector3d OcamCamera::unproject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d ab = ocam_from_pixel_ * (pixel - offset_);
  const double r = ab.norm();
  if (r <= kAxisEpsilon) return {0.0, 0.0, 1.0};
  // Start from the camera-to-world polynomial when there is one, then refine on ρ(θ) = r so that
  // project(unproject(pixel)) returns the pixel (the two polynomials differ by ~2e-5 rad).
  double theta = -kPi / 4;
  if (!params_.poly_cam2world.empty()) {
    theta = std::atan(horner(params_.poly_cam2world, r) / r);
  }
  for (int i = 0; i < kNewtonIterations; ++i) {
    const double slope = drho(theta);
    if (std::abs(slope) < 1e-12) break;
    const double step = (rho(theta) - r) / slope;
    theta -= step;
    if (std::abs(step) < 1e-14) break;
  }
  // A point at elevation θ: (a, b) direction with ‖(x, y)‖ = cos θ, z = sin θ.
  const Eigen::Vector3d p_ocam(ab.x() / r * std::cos(theta), ab.y() / r * std::cos(theta),
                               std::sin(theta));
  // ocam_from_cv_ is a signed permutation: its inverse is its transpose.
  return (ocam_from_cv_.transpose() * p_ocam).normalized();
}

std::unique_ptr<CameraModel> OcamCamera::transformed(const PixelTransform& t, int width,
                                                     int height) const {
  auto out = std::make_unique<OcamCamera>(*this);
  const Eigen::Matrix2d scale = Eigen::Vector2d(t.scale_u, t.scale_v).asDiagonal();
  out->pixel_from_ocam_ = scale * pixel_from_ocam_;
  out->offset_ = t.apply(offset_);
  out->ocam_from_pixel_ = checked_inverse(out->pixel_from_ocam_, "ocam camera");
  out->width_ = width;
  out->height_ = height;
  out->image_circle_radius_ = image_circle_radius_ * std::abs(t.scale_u);
  out->pixel_transform_ = t.after(pixel_transform_);
  return out;
}

std::unique_ptr<CameraModel> OcamCamera::clone() const {
  return std::make_unique<OcamCamera>(*this);
}

std::string OcamCamera::describe() const {
  std::ostringstream s;
  s << "ocam " << width_ << "x" << height_ << " ("
    << (params_.convention == Convention::kUnrealEgo ? "unrealego" : "ocamcalib")
    << " convention), centre (" << offset_.x() << ", " << offset_.y() << ") px, "
    << params_.poly_world2cam.size() << " world2cam coefficients, field of view "
    << 2 * max_incidence_angle_ * 180 / kPi << " deg";
  return s.str();
}

// ---------------------------------------------------------------------------------------------
// Kannala–Brandt

KannalaBrandtCamera::KannalaBrandtCamera(const Params& params)
    : CameraModel(params.width, params.height, params.max_incidence_angle,
                  params.image_circle_radius),
      params_(params) {
  require_size(params.width, params.height, "kannala_brandt camera");
  if (params.fx == 0.0 || params.fy == 0.0) {
    throw std::invalid_argument("kannala_brandt camera: fx and fy must be non-zero");
  }
  pixel_from_normalized_ << params.fx, params.fx * params.skew, 0.0, params.fy;
  offset_ = {params.cx, params.cy};
  normalized_from_pixel_ = checked_inverse(pixel_from_normalized_, "kannala_brandt camera");
  if (max_incidence_angle_ <= 0.0) {
    max_incidence_angle_ = 95.0 * kPi / 180.0;
    if (image_circle_radius_ > 0.0) {
      const double f = std::min(std::abs(params.fx), std::abs(params.fy));
      double lo = 0.0, hi = kPi;
      if (distort(hi) * f > image_circle_radius_) {
        for (int i = 0; i < 60; ++i) {
          const double mid = 0.5 * (lo + hi);
          (distort(mid) * f < image_circle_radius_ ? lo : hi) = mid;
        }
        max_incidence_angle_ = lo;
      }
    }
  }
}

double KannalaBrandtCamera::distort(double theta) const {
  const double t2 = theta * theta;
  return theta *
         (1.0 + t2 * (params_.k1 + t2 * (params_.k2 + t2 * (params_.k3 + t2 * params_.k4))));
}

double KannalaBrandtCamera::ddistort(double theta) const {
  const double t2 = theta * theta;
  return 1.0 + t2 * (3 * params_.k1 +
                     t2 * (5 * params_.k2 + t2 * (7 * params_.k3 + 9 * t2 * params_.k4)));
}

Projection KannalaBrandtCamera::project(const Eigen::Vector3d& p_in_cam) const {
  const double n = std::hypot(p_in_cam.x(), p_in_cam.y());
  Projection out;
  const double theta = std::atan2(n, p_in_cam.z());
  Eigen::Vector2d xy_d = Eigen::Vector2d::Zero();
  if (n > kAxisEpsilon) xy_d = Eigen::Vector2d(p_in_cam.x(), p_in_cam.y()) * (distort(theta) / n);
  out.pixel = pixel_from_normalized_ * xy_d + offset_;
  out.valid = (n > kAxisEpsilon || p_in_cam.z() > 0.0) && theta <= max_incidence_angle_ &&
              in_image(out.pixel);
  return out;
}

Eigen::Vector3d KannalaBrandtCamera::unproject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xy_d = normalized_from_pixel_ * (pixel - offset_);
  const double theta_d = xy_d.norm();
  if (theta_d <= kAxisEpsilon) return {0.0, 0.0, 1.0};
  double theta = theta_d;
  for (int i = 0; i < kNewtonIterations; ++i) {
    const double slope = ddistort(theta);
    if (std::abs(slope) < 1e-12) break;
    const double step = (distort(theta) - theta_d) / slope;
    theta -= step;
    if (std::abs(step) < 1e-14) break;
  }
  const double s = std::sin(theta) / theta_d;
  return Eigen::Vector3d(xy_d.x() * s, xy_d.y() * s, std::cos(theta)).normalized();
}

std::unique_ptr<CameraModel> KannalaBrandtCamera::transformed(const PixelTransform& t, int width,
                                                              int height) const {
  // u' = s_u·(fx·(x + α·y) + cx) + o_u: the transform folds into fx, cx (likewise v), exactly.
  Params p = params_;
  p.width = width;
  p.height = height;
  p.fx = t.scale_u * params_.fx;
  p.cx = t.scale_u * params_.cx + t.offset_u;
  p.fy = t.scale_v * params_.fy;
  p.cy = t.scale_v * params_.cy + t.offset_v;
  p.image_circle_radius = image_circle_radius_ * std::abs(t.scale_u);
  p.max_incidence_angle = max_incidence_angle_;
  return std::make_unique<KannalaBrandtCamera>(p);
}

std::unique_ptr<CameraModel> KannalaBrandtCamera::clone() const {
  return std::make_unique<KannalaBrandtCamera>(*this);
}

std::string KannalaBrandtCamera::describe() const {
  std::ostringstream s;
  s << "kannala_brandt " << width_ << "x" << height_ << ", f (" << params_.fx << ", " << params_.fy
    << ") px, centre (" << params_.cx << ", " << params_.cy << ") px, k (" << params_.k1 << ", "
    << params_.k2 << ", " << params_.k3 << ", " << params_.k4 << "), field of view "
    << 2 * max_incidence_angle_ * 180 / kPi << " deg";
  return s.str();
}

namespace {

constexpr int kMaxImageSide = 65536;

std::optional<CameraParameterProblem> size_problem(int width, int height) {
  if (width < 1 || width > kMaxImageSide)
    return {{"width", "must be 1.." + std::to_string(kMaxImageSide) + " pixels"}};
  if (height < 1 || height > kMaxImageSide)
    return {{"height", "must be 1.." + std::to_string(kMaxImageSide) + " pixels"}};
  return std::nullopt;
}

std::string number_text(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

// A principal point or distortion centre may sit off the image, but not by more than the image.
std::optional<CameraParameterProblem> centre_problem(const char* key, double value, int side) {
  if (!std::isfinite(value)) return {{key, "is not a finite number (" + number_text(value) + ")"}};
  if (value < -side || value > 2.0 * side) {
    return {{key, "is " + number_text(value) + " pixels, outside -" + std::to_string(side) + ".." +
                      std::to_string(2 * side) + " for a " + std::to_string(side) +
                      "-pixel image side"}};
  }
  return std::nullopt;
}

std::optional<CameraParameterProblem> finite_problem(const char* key, double value) {
  if (std::isfinite(value)) return std::nullopt;
  return {{key, "is not a finite number (" + number_text(value) + ")"}};
}

std::optional<CameraParameterProblem> shared_problem(int width, int height, double circle,
                                                     double max_angle) {
  if (auto s = finite_problem("image_circle_radius", circle)) return s;
  const double diagonal = std::hypot(width, height);
  if (circle < 0.0 || circle > diagonal) {
    return {{"image_circle_radius",
             "is " + number_text(circle) + " pixels; it must be 0 (none) up to " +
                 number_text(std::round(diagonal)) + " (the image diagonal)"}};
  }
  if (auto s = finite_problem("max_incidence_angle_deg", max_angle)) return s;
  if (max_angle < 0.0 || max_angle > kPi) {
    return {{"max_incidence_angle_deg", "is " + number_text(max_angle * 180.0 / kPi) +
                                            " degrees; it must be 0 (derived) up to 180"}};
  }
  return std::nullopt;
}

}  // namespace

std::optional<CameraParameterProblem> camera_parameter_problem(
    const KannalaBrandtCamera::Params& p) {
  if (auto s = size_problem(p.width, p.height)) return s;
  const int largest = std::max(p.width, p.height);
  for (const auto& [key, f] : {std::pair<const char*, double>{"fx", p.fx}, {"fy", p.fy}}) {
    if (auto s = finite_problem(key, f)) return s;
    if (f <= 0.0 || f > 100.0 * largest) {
      return {{key, "is " + number_text(f) +
                        " pixels; a focal length must be above 0 and at most " +
                        std::to_string(100 * largest) + " (100 image sides)"}};
    }
  }
  if (auto s = centre_problem("cx", p.cx, p.width)) return s;
  if (auto s = centre_problem("cy", p.cy, p.height)) return s;
  if (auto s = finite_problem("skew", p.skew)) return s;
  for (double k : {p.k1, p.k2, p.k3, p.k4}) {
    if (auto s = finite_problem("k", k)) return s;
  }
  return shared_problem(p.width, p.height, p.image_circle_radius, p.max_incidence_angle);
}

std::optional<CameraParameterProblem> camera_parameter_problem(const OcamCamera::Params& p) {
  if (auto s = size_problem(p.width, p.height)) return s;
  if (p.poly_world2cam.empty()) return {{"poly_world2cam", "must not be empty"}};
  for (double v : p.poly_world2cam) {
    if (auto s = finite_problem("poly_world2cam", v)) return s;
  }
  for (double v : p.poly_cam2world) {
    if (auto s = finite_problem("poly_cam2world", v)) return s;
  }
  if (auto s = centre_problem("center", p.center_u, p.width)) return s;
  if (auto s = centre_problem("center", p.center_v, p.height)) return s;
  for (double v : {p.c, p.d, p.e}) {
    if (auto s = finite_problem("affine", v)) return s;
  }
  return shared_problem(p.width, p.height, p.image_circle_radius, p.max_incidence_angle);
}

}  // namespace ego3dpose
