#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <opencv2/core.hpp>

#include <ego3dpose/sim/planar_target.hpp>

namespace ego3dpose::sim {
namespace {

// Bilinear texture lookup at continuous texture coordinates (pixel corners at integers).
double texel(const cv::Mat& texture, double x, double y) {
  const double u = x - 0.5;
  const double v = y - 0.5;
  const int u0 = static_cast<int>(std::floor(u));
  const int v0 = static_cast<int>(std::floor(v));
  const double a = u - u0;
  const double b = v - v0;
  auto at = [&](int uu, int vv) {
    uu = std::clamp(uu, 0, texture.cols - 1);
    vv = std::clamp(vv, 0, texture.rows - 1);
    return static_cast<double>(texture.at<uint8_t>(vv, uu));
  };
  return (1 - b) * ((1 - a) * at(u0, v0) + a * at(u0 + 1, v0)) +
         b * ((1 - a) * at(u0, v0 + 1) + a * at(u0 + 1, v0 + 1));
}

}  // namespace

cv::Mat render_planar_target(const CameraModel& camera, const Eigen::Isometry3d& T_cam_from_target,
                             const PlanarTarget& target, const PlanarRenderOptions& options) {
  if (target.texture.empty() || target.texture.type() != CV_8UC1 ||
      !(target.metres_per_pixel > 0.0) || options.supersample < 1) {
    throw std::invalid_argument(
        "render_planar_target: needs an 8-bit grey texture, its scale and supersample >= 1");
  }
  const Eigen::Isometry3d T_target_from_cam = T_cam_from_target.inverse();
  const Eigen::Vector3d origin = T_target_from_cam.translation();  // the camera in target frame
  const Eigen::Matrix3d R = T_target_from_cam.linear();
  const Eigen::Vector2d centre = camera.principal_point();
  const double circle = camera.image_circle_radius();
  const double limit = std::cos(camera.max_incidence_angle());
  const int n = options.supersample;
  const double width_px = target.texture.cols;
  const double height_px = target.texture.rows;

  cv::Mat out(camera.height(), camera.width(), CV_8UC1, cv::Scalar(0));
  cv::parallel_for_(cv::Range(0, camera.height()), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < camera.width(); ++u) {
        double sum = 0.0;
        int inside = 0;
        for (int sy = 0; sy < n; ++sy) {
          for (int sx = 0; sx < n; ++sx) {
            const Eigen::Vector2d pixel(u - 0.5 + (sx + 0.5) / n, v - 0.5 + (sy + 0.5) / n);
            if (circle > 0.0 && (pixel - centre).norm() > circle) continue;
            const Eigen::Vector3d ray_in_cam = camera.unproject(pixel);
            if (ray_in_cam.z() < limit) continue;
            ++inside;
            const Eigen::Vector3d ray = R * ray_in_cam;
            double value = options.background;
            if (std::abs(ray.z()) > 1e-12) {
              const double t = -origin.z() / ray.z();
              if (t > 0.0) {
                const Eigen::Vector3d hit = origin + t * ray;
                const double x = hit.x() / target.metres_per_pixel + target.origin_px.x();
                const double y = hit.y() / target.metres_per_pixel + target.origin_px.y();
                if (x >= 0.0 && y >= 0.0 && x < width_px && y < height_px) {
                  // The print faces −z: a ray going along +z sees its front.
                  value = ray.z() > 0.0 ? texel(target.texture, x, y) : options.back_side;
                }
              }
            }
            sum += value;
          }
        }
        // Pixels the image circle's rim cuts are averaged with black, as a lens's would be.
        if (inside > 0) out.at<uint8_t>(v, u) = cv::saturate_cast<uint8_t>(sum / (n * n));
      }
    }
  });
  if (options.noise_std > 0.0) {
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<double> noise(0.0, options.noise_std);
    for (int v = 0; v < out.rows; ++v) {
      for (int u = 0; u < out.cols; ++u) {
        uint8_t& p = out.at<uint8_t>(v, u);
        if (p > 0) p = cv::saturate_cast<uint8_t>(p + noise(rng));
      }
    }
  }
  return out;
}

PlanarTarget printed_target(cv::Mat texture, double square_m, int pixels_per_square,
                            int margin_squares) {
  PlanarTarget target;
  target.texture = std::move(texture);
  target.metres_per_pixel = square_m / pixels_per_square;
  const double margin_px = static_cast<double>(margin_squares) * pixels_per_square;
  target.origin_px = {margin_px, margin_px};
  return target;
}

std::array<cv::Mat, 2> render_planar_target_stereo(const StereoRig& rig,
                                                   const Eigen::Isometry3d& T_left_from_target,
                                                   const PlanarTarget& target,
                                                   PlanarRenderOptions options) {
  std::array<cv::Mat, 2> images;
  images[0] = render_planar_target(*rig.left, T_left_from_target, target, options);
  options.seed += 1;
  images[1] = render_planar_target(
      *rig.right, rig.T_left_from_right().inverse() * T_left_from_target, target, options);
  return images;
}

std::vector<Eigen::Isometry3d> random_target_poses(int count, double width_m, double height_m,
                                                   const TargetPoseRange& range, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Isometry3d> poses;
  const double cos_max = std::cos(range.max_angle_rad);
  for (int i = 0; i < count; ++i) {
    // Directions uniform over the spherical cap (uniform in cos θ), stratified so that a few
    // views already reach every ring.
    const double cos_theta = 1.0 - (1.0 - cos_max) * (i + unit(rng)) / count;
    const double theta = std::acos(std::clamp(cos_theta, -1.0, 1.0));
    const double phi = 2.0 * M_PI * unit(rng);
    const Eigen::Vector3d direction(std::sin(theta) * std::cos(phi),
                                    std::sin(theta) * std::sin(phi), std::cos(theta));
    const double distance =
        range.min_distance_m + (range.max_distance_m - range.min_distance_m) * unit(rng);
    // Face the camera (the target's z along the viewing direction), then tilt and roll.
    const Eigen::Vector3d tilt_axis = direction.unitOrthogonal().normalized();
    const Eigen::Matrix3d facing =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), direction).toRotationMatrix();
    const Eigen::Matrix3d tilt =
        Eigen::AngleAxisd(range.max_tilt_rad * (2.0 * unit(rng) - 1.0),
                          Eigen::AngleAxisd(2.0 * M_PI * unit(rng), direction) * tilt_axis)
            .toRotationMatrix();
    const Eigen::Matrix3d roll =
        Eigen::AngleAxisd(2.0 * M_PI * unit(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = tilt * facing * roll;
    T.translation() =
        distance * direction - T.linear() * Eigen::Vector3d(0.5 * width_m, 0.5 * height_m, 0.0);
    poses.push_back(T);
  }
  return poses;
}

}  // namespace ego3dpose::sim
