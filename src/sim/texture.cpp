#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/sim/texture.hpp>

namespace ego3dpose::sim {

Texture Texture::from_image(const cv::Mat& image, int max_size) {
  if (image.empty() || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    throw std::invalid_argument("texture: needs a non-empty 8-bit image with 1, 3 or 4 channels");
  }
  cv::Mat rgba;
  switch (image.channels()) {
    case 1:
      cv::cvtColor(image, rgba, cv::COLOR_GRAY2RGBA);
      break;
    case 3:
      cv::cvtColor(image, rgba, cv::COLOR_BGR2RGBA);
      break;
    default:
      cv::cvtColor(image, rgba, cv::COLOR_BGRA2RGBA);
      break;
  }
  const int longer = std::max(rgba.cols, rgba.rows);
  if (max_size > 0 && longer > max_size) {
    const double scale = static_cast<double>(max_size) / longer;
    cv::Mat smaller;
    cv::resize(rgba, smaller,
               cv::Size(std::max(1, static_cast<int>(std::lround(rgba.cols * scale))),
                        std::max(1, static_cast<int>(std::lround(rgba.rows * scale)))),
               0, 0, cv::INTER_AREA);
    rgba = smaller;
  }
  Texture t;
  t.has_alpha_ = image.channels() == 4;
  t.log2_size_ = std::log2(static_cast<float>(std::max(rgba.cols, rgba.rows)));
  double weight = 0.0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int y = 0; y < rgba.rows; ++y) {
    const uint8_t* p = rgba.ptr<uint8_t>(y);
    for (int x = 0; x < rgba.cols; ++x, p += 4) {
      const double a = p[3];
      sum += a * Eigen::Vector3d(p[0], p[1], p[2]);
      weight += a;
    }
  }
  t.opaque_mean_ = weight > 0 ? Eigen::Vector3f((sum / (255.0 * weight)).cast<float>())
                              : Eigen::Vector3f::Zero();
  // Each level halves the one above (rounding up), down to 1×1, by area averaging.
  cv::Mat level = rgba;
  while (true) {
    Level l;
    l.width = level.cols;
    l.height = level.rows;
    l.rgba.resize(static_cast<size_t>(l.width) * static_cast<size_t>(l.height) * 4);
    for (int y = 0; y < l.height; ++y) {
      std::copy_n(level.ptr<uint8_t>(y), 4 * l.width,
                  l.rgba.data() + static_cast<size_t>(y) * static_cast<size_t>(l.width) * 4);
    }
    t.levels_.push_back(std::move(l));
    if (level.cols == 1 && level.rows == 1) break;
    cv::Mat next;
    cv::resize(level, next, cv::Size((level.cols + 1) / 2, (level.rows + 1) / 2), 0, 0,
               cv::INTER_AREA);
    level = next;
  }
  return t;
}

Eigen::Vector4f Texture::bilinear(const Level& level, float u, float v) const {
  // Texel centres sit at (i + 0.5) / size; v runs up, rows down.
  const float x = std::clamp(u, 0.0f, 1.0f) * static_cast<float>(level.width) - 0.5f;
  const float y = (1.0f - std::clamp(v, 0.0f, 1.0f)) * static_cast<float>(level.height) - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  // Clamping each tap to the edge repeats the edge texel beyond it.
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
  const int x0 = std::clamp(ix, 0, level.width - 1), x1 = std::clamp(ix + 1, 0, level.width - 1);
  const int y0 = std::clamp(iy, 0, level.height - 1), y1 = std::clamp(iy + 1, 0, level.height - 1);
  const auto texel = [&](int tx, int ty) {
    const uint8_t* p =
        level.rgba.data() +
        (static_cast<size_t>(ty) * static_cast<size_t>(level.width) + static_cast<size_t>(tx)) * 4;
    return Eigen::Vector4f(p[0], p[1], p[2], p[3]);
  };
  const Eigen::Vector4f top = (1.0f - ax) * texel(x0, y0) + ax * texel(x1, y0);
  const Eigen::Vector4f bottom = (1.0f - ax) * texel(x0, y1) + ax * texel(x1, y1);
  const Eigen::Vector4f mixed = (1.0f - ay) * top + ay * bottom;
  return mixed * (1.0f / 255.0f);
}

Eigen::Vector4f Texture::sample(float u, float v, float lod) const {
  const float top = static_cast<float>(levels_.size() - 1);
  if (!(lod > 0.0f)) return bilinear(levels_.front(), u, v);  // also NaN
  if (lod >= top) return bilinear(levels_.back(), u, v);
  const float fl = std::floor(lod);
  const auto l = static_cast<size_t>(fl);
  const float a = lod - fl;
  const Eigen::Vector4f fine = bilinear(levels_[l], u, v);
  if (a < 1e-3f) return fine;
  return (1.0f - a) * fine + a * bilinear(levels_[l + 1], u, v);
}

Eigen::Vector4f Texture::mean() const {
  const uint8_t* p = levels_.back().rgba.data();
  return Eigen::Vector4f(p[0], p[1], p[2], p[3]) * (1.0f / 255.0f);
}

std::shared_ptr<const Texture> load_texture(const std::string& path, int max_size) {
  if (path.empty() || !std::filesystem::is_regular_file(path)) return nullptr;
  const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty() || image.depth() != CV_8U) return nullptr;
  return std::make_shared<const Texture>(Texture::from_image(image, max_size));
}

Eigen::Vector3f SurfaceMaterial::albedo(float u, float v, float lod, float* alpha) const {
  if (!texture) {
    if (alpha) *alpha = 1.0f;
    return colour;
  }
  const Eigen::Vector4f t = texture->sample(u, v, lod);
  if (alpha) *alpha = t[3];
  if (tint_luminance) {
    const Eigen::Vector3f& m = texture->opaque_mean();
    const float mean_luma = std::max(1e-3f, 0.299f * m[0] + 0.587f * m[1] + 0.114f * m[2]);
    const float luma = 0.299f * t[0] + 0.587f * t[1] + 0.114f * t[2];
    return colour * (luma / mean_luma);
  }
  return t.head<3>().cwiseProduct(colour);
}

void MeshSurface::compute_uv_density(const std::vector<Eigen::Vector3f>& positions,
                                     const std::vector<std::array<uint32_t, 3>>& triangles) {
  triangle_uv_density_log2.resize(triangles.size());
  for (size_t t = 0; t < triangles.size(); ++t) {
    const auto& tri = triangles[t];
    const float area =
        (positions[tri[1]] - positions[tri[0]]).cross(positions[tri[2]] - positions[tri[0]]).norm();
    const auto& uv = triangle_uvs[t];
    const Eigen::Vector2f a = uv[1] - uv[0], b = uv[2] - uv[0];
    const float uv_area = std::abs(a.x() * b.y() - a.y() * b.x());
    // Degenerate triangles get the finest level: they are seldom hit, never magnified.
    triangle_uv_density_log2[t] =
        area > 1e-12f && uv_area > 1e-12f ? 0.5f * std::log2(uv_area / area) : -30.0f;
  }
}

float MeshSurface::lod(size_t triangle, float footprint_m) const {
  const SurfaceMaterial& m = materials[triangle_material[triangle]];
  if (!m.texture) return 0.0f;
  return std::log2(std::max(footprint_m, 1e-9f)) + triangle_uv_density_log2[triangle] +
         m.texture->log2_size();
}

}  // namespace ego3dpose::sim
