#pragma once
// Textured surfaces for mesh bodies: a mip-mapped image, the material a triangle is drawn with,
// and the per-triangle texture coordinates the renderer interpolates at a ray's hit.
//
// Texture coordinates follow OBJ (and MakeHuman): u to the right, v *up* from the image's bottom
// row, so image row = (1 − v)·height. Sampling is trilinear: bilinear within the two mip levels
// around the requested level of detail, blended between them; addresses are clamped to the edge.
// The renderer picks the level from the ray's footprint (sim/renderer.hpp).
//
// Thread contract: a Texture and a MeshSurface are immutable after construction; sampling is
// safe from several threads at once.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace cv {
class Mat;
}

namespace ego3dpose::sim {

class Texture {
 public:
  // From an 8-bit image with 1, 3 (BGR) or 4 (BGRA) channels, as OpenCV reads it; shrunk so its
  // longer side is at most `max_size` (0: as it is). Throws std::invalid_argument for another
  // type or an empty image.
  static Texture from_image(const cv::Mat& image, int max_size = 0);

  int width() const { return levels_.front().width; }
  int height() const { return levels_.front().height; }
  int levels() const { return static_cast<int>(levels_.size()); }
  bool has_alpha() const { return has_alpha_; }
  // log2 of the longer side: a footprint of one texture unit is this many levels above level 0.
  float log2_size() const { return log2_size_; }

  // RGBA in 0..1 at (u, v) and level of detail `lod` (0: full size, each step halves it;
  // clamped to the levels there are).
  Eigen::Vector4f sample(float u, float v, float lod = 0.0f) const;
  // The average RGBA of the whole image (its 1×1 level).
  Eigen::Vector4f mean() const;
  // The average RGB of what shows: texels weighted by their alpha.
  const Eigen::Vector3f& opaque_mean() const { return opaque_mean_; }

 private:
  struct Level {
    int width = 0, height = 0;
    std::vector<uint8_t> rgba;  // row-major, top row first
  };
  Eigen::Vector4f bilinear(const Level& level, float u, float v) const;

  std::vector<Level> levels_;
  bool has_alpha_ = false;
  float log2_size_ = 0.0f;
  Eigen::Vector3f opaque_mean_ = Eigen::Vector3f::Zero();
};

// Reads an image file into a texture (see Texture::from_image); nullptr when the file is absent
// or cannot be decoded, so callers can fall back to a flat colour and say so.
std::shared_ptr<const Texture> load_texture(const std::string& path, int max_size = 0);

// How one part of a mesh (skin, an outfit, hair, ...) is drawn.
struct SurfaceMaterial {
  std::string name;
  std::shared_ptr<const Texture> texture;    // null: the flat `colour`
  Eigen::Vector3f colour{1.0f, 1.0f, 1.0f};  // multiplies the texture, or is the colour
  // Texels with alpha below one half let the ray through (hair and eyebrow cards).
  bool alpha_test = false;
  // The texture's brightness (relative to its opaque texels' mean) times `colour`: hair of any
  // colour from one texture.
  bool tint_luminance = false;
  // Where surfaces of several materials meet within a centimetre or so (skin or shoes poking
  // through the clothes over them), the higher layer shows: skin 0, shoes 1, clothes 2, hair 3.
  int layer = 0;

  // RGB albedo at (u, v), level of detail `lod`; `alpha` gets the texel's alpha (1 untextured).
  Eigen::Vector3f albedo(float u, float v, float lod, float* alpha = nullptr) const;
};

// The textured look of a mesh, parallel to its triangles.
struct MeshSurface {
  std::vector<std::array<Eigen::Vector2f, 3>> triangle_uvs;  // per corner
  std::vector<uint8_t> triangle_material;                    // into materials
  // log2 √(UV area / surface area in m²): texture units per metre of surface, from the rest
  // pose (a pose's stretch changes it little), for choosing mip levels.
  std::vector<float> triangle_uv_density_log2;
  std::vector<SurfaceMaterial> materials;

  // Fills triangle_uv_density_log2 from the mesh's rest positions.
  void compute_uv_density(const std::vector<Eigen::Vector3f>& positions,
                          const std::vector<std::array<uint32_t, 3>>& triangles);
  // The material's level of detail for a ray footprint of `footprint_m` metres on the triangle.
  float lod(size_t triangle, float footprint_m) const;
};

}  // namespace ego3dpose::sim
