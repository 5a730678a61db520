#include <algorithm>
#include <cmath>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/sim/renderer.hpp>

namespace ego3dpose::sim {
namespace {

// A capsule moved into the camera frame, with the terms of the ray test that do not depend on
// the ray (the ray starts at the camera origin).
struct CamCapsule {
  Eigen::Vector3f a, ba, b;
  float baba, baoa, oaoa, r2, r, inv_baba;
  Eigen::Vector3f perp;  // a direction across the capsule, for check patterns
  Eigen::Vector3f centre;
  float bound_r;
  uint8_t material;
  uint8_t index;
};

CamCapsule to_cam(const Capsule& c, const Eigen::Isometry3d& T_cam_from_world, int index,
                  const Eigen::Vector3d& up_in_cam) {
  CamCapsule k;
  const Eigen::Vector3d a = T_cam_from_world * c.a;
  const Eigen::Vector3d b = T_cam_from_world * c.b;
  k.a = a.cast<float>();
  k.b = b.cast<float>();
  k.ba = (b - a).cast<float>();
  k.baba = static_cast<float>((b - a).squaredNorm());
  k.baoa = static_cast<float>((b - a).dot(-a));
  k.oaoa = static_cast<float>(a.squaredNorm());
  k.r = static_cast<float>(c.radius);
  k.r2 = k.r * k.r;
  k.inv_baba = k.baba > 1e-12f ? 1.0f / k.baba : 0.0f;
  Eigen::Vector3d perp = (b - a).cross(up_in_cam);
  if (perp.norm() < 1e-9) perp = (b - a).cross(Eigen::Vector3d::UnitX());
  if (perp.norm() < 1e-9) perp = Eigen::Vector3d::UnitX();
  k.perp = perp.normalized().cast<float>();
  k.centre = (0.5 * (a + b)).cast<float>();
  k.bound_r = static_cast<float>(0.5 * (b - a).norm() + c.radius);
  k.material = static_cast<uint8_t>(c.material);
  k.index = static_cast<uint8_t>(index);
  return k;
}

// Sphere test from the origin; returns the entry distance or a negative value.
inline float hit_sphere(const Eigen::Vector3f& d, const Eigen::Vector3f& centre, float r2) {
  const float b = d.dot(centre);
  const float c = centre.squaredNorm() - r2;
  const float h = b * b - c;
  if (h < 0.0f) return -1.0f;
  return b - std::sqrt(h);
}

// Ray from the origin along unit `d` against a capsule: entry distance or negative.
inline float hit_capsule(const Eigen::Vector3f& d, const CamCapsule& k) {
  if (k.baba < 1e-12f) return hit_sphere(d, k.a, k.r2);
  const float bard = k.ba.dot(d);
  const float rdoa = -k.a.dot(d);
  const float A = k.baba - bard * bard;
  if (A > 1e-9f) {
    const float B = k.baba * rdoa - k.baoa * bard;
    const float C = k.baba * k.oaoa - k.baoa * k.baoa - k.r2 * k.baba;
    const float h = B * B - A * C;
    if (h < 0.0f) return -1.0f;
    const float t = (-B - std::sqrt(h)) / A;
    const float y = k.baoa + t * bard;
    if (y > 0.0f && y < k.baba) return t;
    return hit_sphere(d, y <= 0.0f ? k.a : k.b, k.r2);
  }
  const float t1 = hit_sphere(d, k.a, k.r2);
  const float t2 = hit_sphere(d, k.b, k.r2);
  if (t1 < 0.0f) return t2;
  if (t2 < 0.0f) return t1;
  return std::min(t1, t2);
}

// World-frame capsule for shadow rays, with its shadow's bounding circle on the floor.
struct ShadowCapsule {
  Eigen::Vector3f a, ba;
  float baba, r2;
  Eigen::Vector2f circle_centre;
  float circle_r2;
};

// Does the ray from `o` along unit `d` hit the capsule at all (t > 0)?
inline bool blocks(const Eigen::Vector3f& o, const Eigen::Vector3f& d, const ShadowCapsule& k) {
  const Eigen::Vector3f oa = o - k.a;
  auto sphere = [&](const Eigen::Vector3f& oc) {
    const float b = d.dot(oc);
    const float c = oc.squaredNorm() - k.r2;
    return c < 0.0f || (b < 0.0f && b * b - c >= 0.0f);
  };
  if (k.baba < 1e-12f) return sphere(oa);
  const float bard = k.ba.dot(d);
  const float baoa = k.ba.dot(oa);
  const float A = k.baba - bard * bard;
  if (A > 1e-9f) {
    const float B = k.baba * oa.dot(d) - baoa * bard;
    const float C = k.baba * oa.squaredNorm() - baoa * baoa - k.r2 * k.baba;
    const float h = B * B - A * C;
    if (h < 0.0f) return false;
    const float t = (-B - std::sqrt(h)) / A;
    const float y = baoa + t * bard;
    if (y > 0.0f && y < k.baba) return t > 0.0f;
  }
  return sphere(oa) || sphere(oa - k.ba);
}

inline Eigen::Vector3f texel(const cv::Mat& tex, float u, float v) {
  const int size = tex.cols;  // square, power of two
  const int mask = size - 1;
  const int x = static_cast<int>(std::floor(u * static_cast<float>(size))) & mask;
  const int y = static_cast<int>(std::floor(v * static_cast<float>(size))) & mask;
  const uint8_t* p = tex.ptr<uint8_t>(y) + 3 * x;
  return {p[0] * (1.0f / 255.0f), p[1] * (1.0f / 255.0f), p[2] * (1.0f / 255.0f)};
}

cv::Mat random_texture(std::mt19937_64& rng, int size) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto colour = [&](double lo, double hi) {
    return cv::Vec3f(static_cast<float>(lo + (hi - lo) * u(rng)),
                     static_cast<float>(lo + (hi - lo) * u(rng)),
                     static_cast<float>(lo + (hi - lo) * u(rng)));
  };
  cv::Mat img(size, size, CV_32FC3);
  const cv::Vec3f c1 = colour(0.1, 0.9);
  const cv::Vec3f c2 = colour(0.1, 0.9);
  const double kind = u(rng);
  const int cells = 1 << static_cast<int>(1 + 3 * u(rng));  // 2..16 repeats
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const int cx = x * cells / size, cy = y * cells / size;
      float w;
      if (kind < 0.35) {
        w = ((cx + cy) & 1) ? 1.0f : 0.0f;  // checks
      } else if (kind < 0.6) {
        w = (cy & 1) ? 1.0f : 0.0f;  // planks / stripes
        if ((x * cells * 4 / size + (cy & 1) * 2) % 8 == 0) w = 0.5f;
      } else if (kind < 0.8) {
        const int gx = x % (size / cells), gy = y % (size / cells);
        w = (gx < 2 || gy < 2) ? 0.0f : 1.0f;  // tiles with grout
      } else {
        w = 0.5f;  // noise only
      }
      img.at<cv::Vec3f>(y, x) = c1 * w + c2 * (1.0f - w);
    }
  }
  // Multi-scale value noise, tileable because the small grids wrap when resized.
  for (int scale : {4, 16, 64}) {
    cv::Mat small(scale, scale, CV_32FC1);
    for (int i = 0; i < scale * scale; ++i)
      small.at<float>(i) = static_cast<float>(u(rng) - 0.5);
    cv::Mat big;
    cv::Mat wrapped;
    cv::copyMakeBorder(small, wrapped, 2, 2, 2, 2, cv::BORDER_WRAP);
    cv::resize(wrapped, big, cv::Size(size + 4 * size / scale, size + 4 * size / scale), 0, 0,
               cv::INTER_CUBIC);
    big = big(cv::Rect(2 * size / scale, 2 * size / scale, size, size)).clone();
    const float amp = static_cast<float>(0.25 * u(rng) * (scale == 64 ? 0.6 : 1.0));
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        const float n = 1.0f + amp * big.at<float>(y, x);
        img.at<cv::Vec3f>(y, x) *= n;
      }
    }
  }
  cv::Mat out;
  img.convertTo(out, CV_8UC3, 255.0);
  return out;
}

Eigen::Vector3f shade_material(const MaterialLook& look, const CamCapsule& k,
                               const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  if (look.pattern == Pattern::kSolid) return look.base_rgb;
  const float s = (p - k.a).dot(k.ba) * (k.baba > 0 ? 1.0f / std::sqrt(k.baba) : 0.0f);
  const int band = static_cast<int>(std::floor(s / look.pattern_period_m));
  int w = band & 1;
  if (look.pattern == Pattern::kChecks) w ^= (n.dot(k.perp) > 0.0f) ? 1 : 0;
  return w ? look.second_rgb : look.base_rgb;
}

// A mesh's clothing patterns in world coordinates: stripes around the body, checks across them.
Eigen::Vector3f shade_mesh_material(const MaterialLook& look, const Eigen::Vector3f& p) {
  if (look.pattern == Pattern::kSolid) return look.base_rgb;
  int w = static_cast<int>(std::floor(p.z() / look.pattern_period_m)) & 1;
  if (look.pattern == Pattern::kChecks) {
    w ^= static_cast<int>(std::floor((p.x() + p.y()) / look.pattern_period_m)) & 1;
  }
  return w ? look.second_rgb : look.base_rgb;
}

Material segment_material(int segment, const Subject& subject) {
  switch (segment) {
    case kSegHead:
    case kSegNeck:
    case kSegHandL:
    case kSegHandR:
      return Material::kSkin;
    case kSegChest:
    case kSegUpperarmL:
    case kSegUpperarmR:
      return Material::kShirt;
    case kSegLowerarmL:
    case kSegLowerarmR:
      return subject.long_sleeves ? Material::kShirt : Material::kSkin;
    case kSegPelvis:
    case kSegThighL:
    case kSegThighR:
      return Material::kTrousers;
    case kSegCalfL:
    case kSegCalfR:
      return subject.shorts ? Material::kSkin : Material::kTrousers;
    default:
      return Material::kShoes;
  }
}

}  // namespace

void pose_mesh(const MeshBody& body, const Subject& subject, const BodyPose& pose, PosedMesh& out) {
  body.pose(pose, subject.thickness, out.positions, &out.normals);
  const auto& mesh = body.mesh();
  out.triangles = &mesh.triangles;
  out.surface = nullptr;
  out.triangle_segment.resize(mesh.triangles.size());
  out.triangle_material.resize(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const uint8_t segment = body.vertex_segment()[mesh.triangles[t][0]];
    out.triangle_segment[t] = segment;
    out.triangle_material[t] = static_cast<uint8_t>(segment_material(segment, subject));
  }
  out.bvh.build(out.positions, mesh.triangles);
}

void pose_mesh(const MeshBody& body, const MeshSurface& surface, double girth, const BodyPose& pose,
               PosedMesh& out) {
  body.pose(pose, girth, out.positions, &out.normals);
  const auto& mesh = body.mesh();
  out.triangles = &mesh.triangles;
  out.surface = &surface;
  out.triangle_segment.resize(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    out.triangle_segment[t] = body.vertex_segment()[mesh.triangles[t][0]];
  out.triangle_material.assign(mesh.triangles.size(), static_cast<uint8_t>(Material::kSkin));
  out.bvh.build(out.positions, mesh.triangles, TriangleBvh::Split::kSurfaceArea);
}

namespace {

// The nearest hit in (t_min, t_max) that is not a transparent texel of an alpha-tested card.
bool nearest_opaque(const PosedMesh& mesh, const Eigen::Vector3f& origin,
                    const Eigen::Vector3f& direction, float t_min, float t_max,
                    TriangleBvh::Hit& hit, float footprint_per_m, const std::vector<int>* roots) {
  // Hair is a few layers of cards; past this many transparent hits the ray is taken as missed.
  constexpr int kMaxTransparentHits = 16;
  float from = t_min;
  for (int card = 0; card < kMaxTransparentHits; ++card) {
    if (!(roots ? mesh.bvh.intersect(origin, direction, from, t_max, hit, *roots)
                : mesh.bvh.intersect(origin, direction, from, t_max, hit))) {
      return false;
    }
    if (!mesh.surface) return true;
    const auto triangle = static_cast<size_t>(hit.triangle);
    const MeshSurface& s = *mesh.surface;
    const SurfaceMaterial& m = s.materials[s.triangle_material[triangle]];
    if (!m.alpha_test) return true;
    const auto& uv = s.triangle_uvs[triangle];
    const Eigen::Vector2f st = (1.0f - hit.u - hit.v) * uv[0] + hit.u * uv[1] + hit.v * uv[2];
    const float lod = footprint_per_m > 0.0f ? s.lod(triangle, hit.t * footprint_per_m) : 0.0f;
    if (m.texture->sample(st.x(), st.y(), lod)[3] >= 0.5f) return true;
    from = hit.t;  // exclusive: the next hit lies beyond this card
  }
  return false;
}

}  // namespace

bool intersect_mesh(const PosedMesh& mesh, const Eigen::Vector3f& origin,
                    const Eigen::Vector3f& direction, float t_min, float t_max,
                    TriangleBvh::Hit& hit, float footprint_per_m, const std::vector<int>* roots) {
  if (!nearest_opaque(mesh, origin, direction, t_min, t_max, hit, footprint_per_m, roots)) {
    return false;
  }
  if (!mesh.surface) return true;
  // Skin or a shoe poking through the clothes over it: a higher layer just behind the hit shows
  // instead. Less than a finger's thickness, so a hand in front of the chest stays a hand.
  constexpr float kLayerDepth = 0.012f;  // metres
  constexpr int kTopLayer = 3;
  const MeshSurface& s = *mesh.surface;
  int layer = s.materials[s.triangle_material[static_cast<size_t>(hit.triangle)]].layer;
  TriangleBvh::Hit behind;
  float from = hit.t;
  const float until = std::min(t_max, hit.t + kLayerDepth);
  while (layer < kTopLayer &&
         nearest_opaque(mesh, origin, direction, from, until, behind, footprint_per_m, roots)) {
    const int l = s.materials[s.triangle_material[static_cast<size_t>(behind.triangle)]].layer;
    if (l > layer) {
      hit = behind;
      layer = l;
    }
    from = behind.t;
  }
  return true;
}

Environment random_environment(uint64_t seed, int index, const Eigen::Vector2d& region_min,
                               const Eigen::Vector2d& region_max) {
  std::mt19937_64 rng(seed * 0x2545F4914F6CDD1DULL + static_cast<uint64_t>(index) * 7919ULL + 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto uf = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  Environment env;
  env.indoor = u(rng) < 0.65;
  char name[32];
  std::snprintf(name, sizeof name, "%s_%03d", env.indoor ? "room" : "outdoor", index);
  env.name = name;
  env.room_min = region_min - Eigen::Vector2d(uf(1.2, 5.0), uf(1.2, 5.0));
  env.room_max = region_max + Eigen::Vector2d(uf(1.2, 5.0), uf(1.2, 5.0));
  if (!env.indoor) {
    env.room_min -= Eigen::Vector2d(200, 200);
    env.room_max += Eigen::Vector2d(200, 200);
  }
  env.wall_height_m = uf(2.4, 4.0);
  env.floor_texture = random_texture(rng, 256);
  env.wall_texture = random_texture(rng, 256);
  env.floor_tile_m = uf(0.5, 3.0);
  env.wall_tile_m = uf(0.8, 4.0);
  const float haze = static_cast<float>(uf(0.75, 0.95));
  env.sky_horizon = Eigen::Vector3f(haze, haze, static_cast<float>(std::min(1.0f, haze + 0.05f)));
  env.sky_zenith =
      Eigen::Vector3f(static_cast<float>(uf(0.2, 0.5)), static_cast<float>(uf(0.4, 0.65)),
                      static_cast<float>(uf(0.75, 1.0)));
  const double elevation = uf(25, 80) * M_PI / 180.0, azimuth = uf(0, 2 * M_PI);
  env.sun_direction_world =
      Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                      std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
  env.light_rgb =
      Eigen::Vector3f(static_cast<float>(uf(0.9, 1.1)), static_cast<float>(uf(0.9, 1.05)),
                      static_cast<float>(uf(0.8, 1.05)));
  env.sun = static_cast<float>(uf(0.3, 0.9));
  env.ambient = static_cast<float>(uf(0.25, 0.6));
  env.vignette = static_cast<float>(uf(0.1, 0.5));
  return env;
}

CameraRays::CameraRays(const CameraModel& camera, int tile_size)
    : camera_(camera.clone()), width_(camera.width()), height_(camera.height()) {
  const size_t n = static_cast<size_t>(width_) * static_cast<size_t>(height_);
  rays_.assign(n, Eigen::Vector3f::Zero());
  radius_.assign(n, -1.0f);
  const Eigen::Vector2d centre = camera.principal_point();
  const double circle = camera.image_circle_radius();
  const double norm_r = circle > 0 ? circle : 0.5 * std::hypot(width_, height_);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const Eigen::Vector2d pixel(x, y);
      const double r = (pixel - centre).norm();
      if (circle > 0 && r > circle) continue;
      const Eigen::Vector3d ray = camera.unproject(pixel);
      if (!ray.allFinite() || ray.norm() < 0.5) continue;
      const Projection back = camera.project(ray);
      if (!back.valid || (back.pixel - pixel).norm() > 0.5) continue;
      const size_t i =
          static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x);
      rays_[i] = ray.normalized().cast<float>();
      radius_[i] = static_cast<float>(r / norm_r);
      ++valid_count_;
    }
  }
  // Footprints: the widest angle to a neighbouring pixel's ray.
  pixel_angle_.assign(n, 0.0f);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const size_t i =
          static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x);
      if (radius_[i] < 0) continue;
      float widest = 0.0f;
      for (const auto& [dx, dy] :
           {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= width_ || ny >= height_) continue;
        const size_t j =
            static_cast<size_t>(ny) * static_cast<size_t>(width_) + static_cast<size_t>(nx);
        if (radius_[j] < 0) continue;
        widest = std::max(widest, std::acos(std::clamp(rays_[i].dot(rays_[j]), -1.0f, 1.0f)));
      }
      pixel_angle_[i] = widest;
    }
  }
  for (int y0 = 0; y0 < height_; y0 += tile_size) {
    for (int x0 = 0; x0 < width_; x0 += tile_size) {
      Tile t{x0, y0, std::min(x0 + tile_size, width_), std::min(y0 + tile_size, height_)};
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (int y = t.y0; y < t.y1; ++y) {
        for (int x = t.x0; x < t.x1; ++x) {
          const size_t i =
              static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x);
          if (radius_[i] >= 0) {
            sum += rays_[i];
            t.any_valid = true;
          }
        }
      }
      if (t.any_valid) {
        t.axis = sum.norm() > 1e-6f ? Eigen::Vector3f(sum.normalized()) : rays_[0];
        float min_cos = 1.0f;
        for (int y = t.y0; y < t.y1; ++y) {
          for (int x = t.x0; x < t.x1; ++x) {
            const size_t i =
                static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x);
            if (radius_[i] >= 0) min_cos = std::min(min_cos, t.axis.dot(rays_[i]));
          }
        }
        // A little slack for the rays between pixel centres (supersampling, rounding).
        t.half_angle = std::acos(std::clamp(min_cos, -1.0f, 1.0f)) + 0.01f;
      }
      tiles_.push_back(t);
    }
  }
}

void render_view(const CameraRays& rays, const RenderInputs& in, cv::Mat& bgr, cv::Mat* labels) {
  const Environment& env = *in.environment;
  const Subject& subject = *in.subject;
  const int W = rays.width(), H = rays.height();
  bgr.create(H, W, CV_8UC3);
  if (labels) labels->create(H, W, CV_8UC1);
  const Eigen::Isometry3d T_cam_from_world = in.T_world_from_cam.inverse();
  const Eigen::Matrix3f R_wc = in.T_world_from_cam.linear().cast<float>();
  const Eigen::Vector3f o_w = in.T_world_from_cam.translation().cast<float>();
  const Eigen::Vector3d up_in_cam = T_cam_from_world.linear() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3f light_cam =
      (T_cam_from_world.linear() * env.sun_direction_world).cast<float>();
  const float floor_light =
      env.ambient + env.sun * std::max(0.0f, static_cast<float>(env.sun_direction_world.z()));

  std::vector<CamCapsule> caps;
  caps.reserve(in.capsules->size());
  for (size_t i = 0; i < in.capsules->size(); ++i) {
    caps.push_back(to_cam((*in.capsules)[i], T_cam_from_world, static_cast<int>(i), up_in_cam));
  }
  // Per capsule: angular radius of its bounding sphere as seen from the camera. A mesh body is
  // culled by its capsules too, their bounds grown by more than the mesh reaches beyond them
  // (fingers, hair, clothes): tiles that no grown bound touches skip the mesh.
  constexpr float kMeshBeyondCapsules = 0.15f;  // metres
  const float margin = in.mesh ? kMeshBeyondCapsules : 0.0f;
  std::vector<float> cap_angle(caps.size());
  std::vector<Eigen::Vector3f> cap_dir(caps.size());
  for (size_t i = 0; i < caps.size(); ++i) {
    const float dist = caps[i].centre.norm();
    const float bound = caps[i].bound_r + margin;
    if (dist <= bound * 1.0001f) {
      cap_angle[i] = 4.0f;  // the camera is inside the bound: test every ray
      cap_dir[i] = Eigen::Vector3f::UnitZ();
    } else {
      cap_angle[i] = std::asin(bound / dist);
      cap_dir[i] = caps[i].centre / dist;
    }
  }

  const float inv_floor_tile = static_cast<float>(1.0 / env.floor_tile_m);
  const float inv_wall_tile = static_cast<float>(1.0 / env.wall_tile_m);
  const float xmin = static_cast<float>(env.room_min.x()),
              xmax = static_cast<float>(env.room_max.x());
  const float ymin = static_cast<float>(env.room_min.y()),
              ymax = static_cast<float>(env.room_max.y());
  const float wall_h = static_cast<float>(env.wall_height_m);
  const Eigen::Vector3f light = env.light_rgb;
  const auto& ray_table = rays.rays();
  const auto& radius = rays.radius();
  const auto& pixel_angle = rays.pixel_angle();
  std::vector<int> candidates;
  candidates.reserve(caps.size());
  // Body shadows on the floor: each capsule's bounding sphere, pushed along the sun onto z = 0,
  // bounds its shadow by a circle (stretched by 1 / sun elevation).
  const Eigen::Vector3f sun_w = env.sun_direction_world.cast<float>();
  const float shadow_light = env.ambient;
  std::vector<ShadowCapsule> shadow;
  if (sun_w.z() > 0.05f) {
    for (const Capsule& c : *in.capsules) {
      ShadowCapsule k;
      k.a = c.a.cast<float>();
      k.ba = (c.b - c.a).cast<float>();
      k.baba = k.ba.squaredNorm();
      k.r2 = static_cast<float>(c.radius * c.radius);
      const Eigen::Vector3f centre = k.a + 0.5f * k.ba;
      const float bound = 0.5f * std::sqrt(k.baba) + static_cast<float>(c.radius);
      const Eigen::Vector3f on_floor = centre - (centre.z() / sun_w.z()) * sun_w;
      k.circle_centre = on_floor.head<2>();
      const float r = bound / sun_w.z();
      k.circle_r2 = r * r;
      shadow.push_back(k);
    }
  }

  // Textured (MakeHuman) bodies are culled per tile by their BVH's subtrees instead: hair and
  // loose clothes reach beyond the capsules' margin, and the camera sits inside the head
  // capsule's bound, which culls nothing. The subtrees' bounding spheres, in the camera frame.
  // (Mesh bodies without a surface keep the capsule culling: their renders stay as they were.)
  constexpr int kMeshCullSubtrees = 192;
  const bool cull_by_subtrees = in.mesh && in.mesh->surface;
  std::vector<int> subtrees, tile_subtrees;
  std::vector<Eigen::Vector3f> subtree_dir;
  std::vector<float> subtree_angle;
  if (cull_by_subtrees) {
    subtrees = in.mesh->bvh.cut(kMeshCullSubtrees);
    // Farthest first: the BVH searches the last first, and a near hit prunes the far subtrees.
    std::vector<float> distance(in.mesh->bvh.node_count());
    for (int node : subtrees) {
      Eigen::Vector3f centre;
      float r = 0.0f;
      in.mesh->bvh.node_sphere(node, centre, r);
      distance[static_cast<size_t>(node)] = (centre - o_w).norm() - r;
    }
    std::sort(subtrees.begin(), subtrees.end(), [&](int a, int b) {
      return distance[static_cast<size_t>(a)] > distance[static_cast<size_t>(b)];
    });
    const Eigen::Matrix3f R_cw = R_wc.transpose();
    for (int node : subtrees) {
      Eigen::Vector3f centre;
      float r = 0.0f;
      in.mesh->bvh.node_sphere(node, centre, r);
      const Eigen::Vector3f c = R_cw * (centre - o_w);
      const float dist = c.norm();
      if (dist <= r * 1.0001f) {
        subtree_angle.push_back(4.0f);  // the camera is inside: every ray
        subtree_dir.push_back(Eigen::Vector3f::UnitZ());
      } else {
        subtree_angle.push_back(std::asin(r / dist));
        subtree_dir.push_back(c / dist);
      }
    }
  }

  for (const auto& tile : rays.tiles()) {
    candidates.clear();
    tile_subtrees.clear();
    if (tile.any_valid) {
      for (size_t i = 0; i < caps.size(); ++i) {
        const float limit = cap_angle[i] + tile.half_angle;
        if (limit >= static_cast<float>(M_PI) || tile.axis.dot(cap_dir[i]) >= std::cos(limit)) {
          candidates.push_back(static_cast<int>(i));
        }
      }
      for (size_t k = 0; k < subtrees.size(); ++k) {
        const float limit = subtree_angle[k] + tile.half_angle;
        if (limit >= static_cast<float>(M_PI) || tile.axis.dot(subtree_dir[k]) >= std::cos(limit)) {
          tile_subtrees.push_back(subtrees[k]);
        }
      }
    }
    for (int y = tile.y0; y < tile.y1; ++y) {
      uint8_t* out = bgr.ptr<uint8_t>(y);
      uint8_t* lab = labels ? labels->ptr<uint8_t>(y) : nullptr;
      for (int x = tile.x0; x < tile.x1; ++x) {
        const size_t i = static_cast<size_t>(y) * static_cast<size_t>(W) + static_cast<size_t>(x);
        const float rr = radius[i];
        if (rr < 0.0f) {
          out[3 * x] = out[3 * x + 1] = out[3 * x + 2] = 0;
          if (lab) lab[x] = kBackgroundLabel;
          continue;
        }
        const Eigen::Vector3f& d = ray_table[i];
        float best_t = 1e30f;
        int best = -1;
        TriangleBvh::Hit mesh_hit;
        const bool on_mesh =
            cull_by_subtrees
                ? !tile_subtrees.empty() && intersect_mesh(*in.mesh, o_w, R_wc * d, 1e-4f, 1e30f,
                                                           mesh_hit, pixel_angle[i], &tile_subtrees)
                : in.mesh && !candidates.empty() &&
                      intersect_mesh(*in.mesh, o_w, R_wc * d, 1e-4f, 1e30f, mesh_hit);
        if (!in.mesh) {  // a mesh body is the mesh alone
          for (int c : candidates) {
            const float t = hit_capsule(d, caps[static_cast<size_t>(c)]);
            if (t > 1e-4f && t < best_t) {
              best_t = t;
              best = c;
            }
          }
        }
        Eigen::Vector3f rgb;
        if (on_mesh && in.mesh && in.mesh->triangles) {
          const PosedMesh& m = *in.mesh;
          const auto triangle = static_cast<size_t>(mesh_hit.triangle);
          const auto& tri = (*m.triangles)[triangle];
          const Eigen::Vector3f dw = R_wc * d;
          const Eigen::Vector3f p = o_w + mesh_hit.t * dw;
          Eigen::Vector3f n = ((1.0f - mesh_hit.u - mesh_hit.v) * m.normals[tri[0]] +
                               mesh_hit.u * m.normals[tri[1]] + mesh_hit.v * m.normals[tri[2]])
                                  .normalized();
          if (n.dot(dw) > 0.0f) n = -n;  // seen from inside a thin part: light its near side
          Eigen::Vector3f albedo;
          if (m.surface) {
            // The texture at the hit, its mip level from the ray's footprint on the surface
            // (wider where the surface is seen obliquely; at most two levels for that).
            const MeshSurface& s = *m.surface;
            const auto& uv = s.triangle_uvs[triangle];
            const Eigen::Vector2f st =
                (1.0f - mesh_hit.u - mesh_hit.v) * uv[0] + mesh_hit.u * uv[1] + mesh_hit.v * uv[2];
            const float cos_in = std::max(0.25f, -n.dot(dw));
            const float lod = s.lod(triangle, mesh_hit.t * pixel_angle[i] / cos_in);
            albedo = s.materials[s.triangle_material[triangle]].albedo(st.x(), st.y(), lod);
          } else {
            albedo = shade_mesh_material(subject.looks[m.triangle_material[triangle]], p);
          }
          const float lambert = std::max(0.0f, n.dot(sun_w));
          const float facing = 0.75f + 0.25f * std::max(0.0f, -n.dot(dw));
          rgb = albedo.cwiseProduct(light) * ((env.ambient + env.sun * lambert) * facing);
          if (lab) lab[x] = m.triangle_segment[triangle];
        } else if (best >= 0) {
          const CamCapsule& k = caps[static_cast<size_t>(best)];
          const Eigen::Vector3f p = best_t * d;
          float s = k.baba > 0 ? std::clamp((p - k.a).dot(k.ba) * k.inv_baba, 0.0f, 1.0f) : 0.0f;
          const Eigen::Vector3f n = ((p - (k.a + s * k.ba)) / k.r).normalized();
          const MaterialLook& look = subject.looks[k.material];
          const Eigen::Vector3f albedo = shade_material(look, k, p, n);
          const float lambert = std::max(0.0f, n.dot(light_cam));
          // Faces turned away from the camera get a touch of rim darkening.
          const float facing = 0.75f + 0.25f * std::max(0.0f, -n.dot(d));
          rgb = albedo.cwiseProduct(light) * ((env.ambient + env.sun * lambert) * facing);
          if (lab) lab[x] = k.index;
        } else {
          if (lab) lab[x] = kBackgroundLabel;
          const Eigen::Vector3f dw = R_wc * d;
          const float tx = dw.x() > 1e-6f    ? (xmax - o_w.x()) / dw.x()
                           : dw.x() < -1e-6f ? (xmin - o_w.x()) / dw.x()
                                             : 1e30f;
          const float ty = dw.y() > 1e-6f    ? (ymax - o_w.y()) / dw.y()
                           : dw.y() < -1e-6f ? (ymin - o_w.y()) / dw.y()
                                             : 1e30f;
          const float t_wall = std::min(tx, ty);
          const float t_floor = dw.z() < -1e-6f ? -o_w.z() / dw.z() : 1e30f;
          if (t_floor < t_wall) {
            const Eigen::Vector3f p = o_w + t_floor * dw;
            float lit = floor_light;
            for (const ShadowCapsule& k : shadow) {
              if ((p.head<2>() - k.circle_centre).squaredNorm() <= k.circle_r2 &&
                  blocks(p, sun_w, k)) {
                lit = shadow_light;
                break;
              }
            }
            rgb = texel(env.floor_texture, p.x() * inv_floor_tile, p.y() * inv_floor_tile) * lit;
            if (!env.indoor) {
              const float fog = 1.0f - std::exp(-t_floor * 0.03f);
              rgb = rgb * (1.0f - fog) + env.sky_horizon * fog;
            }
            rgb = rgb.cwiseProduct(light);
          } else {
            const float z = o_w.z() + t_wall * dw.z();
            if (z < wall_h && env.indoor) {
              const Eigen::Vector3f p = o_w + t_wall * dw;
              const float along = tx < ty ? p.y() : p.x();
              const float wall_light = env.ambient + 0.5f * env.sun;
              rgb = texel(env.wall_texture, along * inv_wall_tile, z * inv_wall_tile)
                        .cwiseProduct(light) *
                    wall_light;
            } else {
              const float e = std::clamp(dw.z(), 0.0f, 1.0f);
              rgb = env.sky_horizon * (1.0f - e) + env.sky_zenith * e;
            }
          }
        }
        const float vig = 1.0f - env.vignette * rr * rr;
        rgb *= 255.0f * vig;
        // BGR order for OpenCV.
        out[3 * x] = static_cast<uint8_t>(std::clamp(rgb.z(), 0.0f, 255.0f));
        out[3 * x + 1] = static_cast<uint8_t>(std::clamp(rgb.y(), 0.0f, 255.0f));
        out[3 * x + 2] = static_cast<uint8_t>(std::clamp(rgb.x(), 0.0f, 255.0f));
      }
    }
  }
}

int intersect_capsules(const std::vector<Capsule>& capsules_in_cam, const Eigen::Vector3d& ray,
                       double max_t, double& t, const Eigen::Vector3d* point) {
  const Eigen::Vector3f d = ray.normalized().cast<float>();
  int best = -1;
  float best_t = static_cast<float>(max_t);
  for (size_t i = 0; i < capsules_in_cam.size(); ++i) {
    const Capsule& c = capsules_in_cam[i];
    if (point) {
      // Skip the capsules the point lies inside: they are its own body part.
      const Eigen::Vector3d ba = c.b - c.a;
      const double h = ba.squaredNorm() > 0
                           ? std::clamp((*point - c.a).dot(ba) / ba.squaredNorm(), 0.0, 1.0)
                           : 0.0;
      if ((*point - (c.a + h * ba)).norm() <= c.radius + 1e-6) continue;
    }
    const CamCapsule k =
        to_cam(c, Eigen::Isometry3d::Identity(), static_cast<int>(i), Eigen::Vector3d::UnitZ());
    const float hit = hit_capsule(d, k);
    if (hit > 1e-4f && hit < best_t) {
      best_t = hit;
      best = static_cast<int>(i);
    }
  }
  t = static_cast<double>(best_t);
  return best;
}

namespace {

// Whether the mesh lies between the camera and a joint. The joint is inside the body, so the ray
// always passes through the flesh around it: hits on the segments that meet at the joint, within
// kOwnFlesh of it, do not count.
bool mesh_occludes(const PosedMesh& mesh, const Eigen::Isometry3d& T_world_from_cam,
                   const BodyPose& pose, int joint) {
  constexpr float kOwnFlesh = 0.15f;  // metres: more than any limb's radius, less than a forearm
  const Eigen::Vector3f origin = T_world_from_cam.translation().cast<float>();
  const Eigen::Vector3f to_joint = pose.p_world[static_cast<size_t>(joint)].cast<float>() - origin;
  const float distance = to_joint.norm();
  const Eigen::Vector3f d = to_joint / distance;
  float t_min = 1e-4f;
  for (int step = 0; step < 64; ++step) {
    TriangleBvh::Hit hit;
    if (!intersect_mesh(mesh, origin, d, t_min, distance, hit)) return false;
    const int segment = mesh.triangle_segment[static_cast<size_t>(hit.triangle)];
    if (distance - hit.t > kOwnFlesh || !mesh_segment_meets_joint(segment, joint)) return true;
    t_min = hit.t + 1e-4f;
  }
  return false;
}

}  // namespace

ViewGroundTruth compute_ground_truth(const CameraModel& camera,
                                     const Eigen::Isometry3d& T_world_from_cam,
                                     const BodyPose& pose, const std::vector<Capsule>& capsules,
                                     const PosedMesh* mesh) {
  ViewGroundTruth gt;
  gt.T_world_from_cam = T_world_from_cam;
  const Eigen::Isometry3d T_cam_from_world = T_world_from_cam.inverse();
  std::vector<Capsule> in_cam = capsules;
  for (auto& c : in_cam) {
    c.a = T_cam_from_world * c.a;
    c.b = T_cam_from_world * c.b;
  }
  const auto& joints = unrealego_body_joints();
  for (size_t j = 0; j < joints.size(); ++j) {
    const Eigen::Vector3d p = T_cam_from_world * pose.p_world[static_cast<size_t>(joints[j])];
    gt.p_joint_in_cam[j] = p;
    const Projection proj = camera.project(p);
    gt.pts2d[j] = proj.pixel;
    const double r = (proj.pixel - camera.principal_point()).norm();
    gt.in_view[j] =
        proj.valid && (camera.image_circle_radius() <= 0 || r <= camera.image_circle_radius());
    if (mesh) {
      gt.occluded[j] = mesh_occludes(*mesh, T_world_from_cam, pose, joints[j]);
    } else {
      double t = 0.0;
      gt.occluded[j] = intersect_capsules(in_cam, p, p.norm(), t, &p) >= 0;
    }
  }
  gt.p_pelvis_in_cam = T_cam_from_world * pose.p_world[kPelvis];
  gt.pelvis_2d = camera.project(gt.p_pelvis_in_cam).pixel;
  return gt;
}

cv::Mat CameraRays::mask() const {
  cv::Mat m(height_, width_, CV_8UC1);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      m.at<uint8_t>(y, x) =
          radius_[static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)] >=
                  0
              ? 255
              : 0;
    }
  }
  return m;
}

void augment_image(cv::Mat& bgr, const AugmentOptions& options, std::mt19937_64& rng,
                   const cv::Mat* mask) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double gain = 1.0 + options.exposure_range * (2 * u(rng) - 1);
  cv::Scalar channel_gain;
  for (int c = 0; c < 3; ++c)
    channel_gain[c] = gain * (1.0 + options.color_shift * (2 * u(rng) - 1));
  const bool blur = u(rng) < options.blur_probability;
  const double sigma = 0.3 + (options.blur_sigma_max - 0.3) * u(rng);
  const double noise = options.noise_std_max * u(rng);
  const bool jpeg = u(rng) < options.jpeg_probability;
  const int quality = 40 + static_cast<int>(55 * u(rng));
  const uint64_t noise_seed = rng();

  cv::Mat f;
  bgr.convertTo(f, CV_32FC3);
  cv::multiply(f, channel_gain, f);
  if (blur && options.blur_sigma_max > 0.3) cv::GaussianBlur(f, f, cv::Size(0, 0), sigma);
  if (noise > 0.0) {
    cv::Mat n(f.size(), CV_32FC3);
    cv::RNG cvrng(noise_seed);
    cvrng.fill(n, cv::RNG::NORMAL, 0.0, noise);
    f += n;
  }
  f.convertTo(bgr, CV_8UC3);
  if (jpeg) {
    std::vector<uint8_t> buf;
    cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
    bgr = cv::imdecode(buf, cv::IMREAD_COLOR);
  }
  if (mask) bgr.setTo(cv::Scalar::all(0), *mask == 0);
}

}  // namespace ego3dpose::sim
