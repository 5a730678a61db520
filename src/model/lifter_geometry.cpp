#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/model/lifter_geometry.hpp>

namespace ego3dpose::model {

namespace {

Eigen::Vector3d ray_at(const CameraModel& camera, Eigen::Vector2d pixel) {
  const Eigen::Vector2d centre = camera.principal_point();
  const double radius = camera.image_circle_radius();
  const double r = (pixel - centre).norm();
  // Outside the image circle a lens model may not be defined (or may fold back): use the ray of
  // the circle's edge in the same direction. No joint peak should land there; if one does, its
  // ray stays finite and continuous.
  if (radius > 0.0 && r > radius) pixel = centre + (pixel - centre) * (radius / r);
  Eigen::Vector3d ray = camera.unproject(pixel);
  if (!ray.allFinite() || ray.norm() < 1e-9) ray = Eigen::Vector3d::UnitZ();
  return ray.normalized();
}

}  // namespace

LifterGeometry LifterGeometry::from_cameras(const CameraModel& left_input,
                                            const CameraModel& right_input,
                                            const Eigen::Isometry3d& T_left_from_right, int grid) {
  if (grid < 2)
    throw std::invalid_argument("lifter geometry: the ray grid needs at least 2 samples");
  if (left_input.width() != left_input.height() || right_input.width() != left_input.width() ||
      right_input.height() != left_input.height()) {
    throw std::invalid_argument(
        "lifter geometry: both input cameras must describe the same square image");
  }
  LifterGeometry g;
  g.image_size = left_input.width();
  g.grid = grid;
  const double step = static_cast<double>(g.image_size) / (grid - 1);
  const std::array<const CameraModel*, 2> cameras{&left_input, &right_input};
  const Eigen::Matrix3d R_left_from_right = T_left_from_right.linear();
  for (size_t view = 0; view < 2; ++view) {
    auto& table = g.rays[view];
    table.resize(static_cast<size_t>(grid) * static_cast<size_t>(grid) * 3);
    for (int v = 0; v < grid; ++v) {
      for (int u = 0; u < grid; ++u) {
        Eigen::Vector3d ray = ray_at(*cameras[view], {-0.5 + u * step, -0.5 + v * step});
        if (view == 1) ray = R_left_from_right * ray;
        const size_t at =
            (static_cast<size_t>(v) * static_cast<size_t>(grid) + static_cast<size_t>(u)) * 3;
        for (int k = 0; k < 3; ++k)
          table[at + static_cast<size_t>(k)] = static_cast<float>(ray[k]);
      }
    }
  }
  g.right_origin_m = T_left_from_right.translation().cast<float>();
  return g;
}

Eigen::Vector3f LifterGeometry::ray(int view, const Eigen::Vector2f& pixel) const {
  const auto& table = rays.at(static_cast<size_t>(view));
  const float scale = static_cast<float>(grid - 1) / static_cast<float>(image_size);
  const auto clamp_index = [&](float x) {
    return std::clamp(x, 0.0F, static_cast<float>(grid - 1));
  };
  const float x = clamp_index((pixel.x() + 0.5F) * scale);
  const float y = clamp_index((pixel.y() + 0.5F) * scale);
  const int x0 = std::min(static_cast<int>(x), grid - 2);
  const int y0 = std::min(static_cast<int>(y), grid - 2);
  const float ax = x - static_cast<float>(x0);
  const float ay = y - static_cast<float>(y0);
  auto at = [&](int u, int v) {
    const size_t i =
        (static_cast<size_t>(v) * static_cast<size_t>(grid) + static_cast<size_t>(u)) * 3;
    return Eigen::Vector3f(table[i], table[i + 1], table[i + 2]);
  };
  const Eigen::Vector3f r = (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) +
                            ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
  return r.normalized();
}

namespace {

// Angle between two unit vectors as 2·asin(‖a − b‖ / 2): exact, and precise for tiny angles
// (acos is not).
double unit_angle(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return 2.0 * std::asin(std::min(1.0, 0.5 * static_cast<double>((a - b).norm())));
}

}  // namespace

double LifterGeometry::max_ray_angle(const LifterGeometry& other) const {
  if (other.grid != grid || other.image_size != image_size) return M_PI;
  double worst = 0.0;
  for (size_t view = 0; view < 2; ++view) {
    for (size_t i = 0; i + 2 < rays[view].size(); i += 3) {
      const Eigen::Vector3f a(rays[view][i], rays[view][i + 1], rays[view][i + 2]);
      const Eigen::Vector3f b(other.rays[view][i], other.rays[view][i + 1],
                              other.rays[view][i + 2]);
      worst = std::max(worst, unit_angle(a, b));
    }
  }
  return worst;
}

double LifterGeometry::mirror_asymmetry() const {
  if (right_origin_m.norm() <= 0.0F || grid < 2) return M_PI;
  const Eigen::Vector3f n = right_origin_m.normalized();
  const auto g = static_cast<size_t>(grid);
  double worst = 0.0;
  for (size_t v = 0; v < g; ++v) {
    for (size_t u = 0; u < g; ++u) {
      const size_t i = 3 * (v * g + u), m = 3 * (v * g + (g - 1 - u));
      const Eigen::Vector3f l(rays[0][i], rays[0][i + 1], rays[0][i + 2]);
      const Eigen::Vector3f r(rays[1][m], rays[1][m + 1], rays[1][m + 2]);
      worst = std::max(worst, unit_angle(l - 2.0F * l.dot(n) * n, r));  // l reflected
    }
  }
  return worst;
}

}  // namespace ego3dpose::model
