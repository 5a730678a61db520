#pragma once
// Ray-cast renderer for the synthetic egocentric views: one ray per pixel through the camera
// model (a ray table precomputed once per camera), intersected with the body's capsules (so
// self-occlusion is exact) and a textured room or open ground under a sky, shaded with one sun
// and ambient light; the image circle is black outside and darkens towards its edge. Or, instead
// of the capsules, a posed mesh body through its BVH: coloured by segment from the subject's
// clothing (the glTF meshes), or textured (MakeHuman bodies: each hit's UVs interpolated, the
// texture sampled trilinearly at the mip level of the ray's footprint, sim/texture.hpp).
//
// Also the per-view ground truth (3D joints in the OpenCV camera frame, 2D joints, in-view and
// occlusion flags) computed with the same camera model and the same capsules.
//
// Thread contract: CameraRays and Renderer are immutable after construction; render() and the
// free functions are safe to call from several threads at once.

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/sim/body.hpp>
#include <ego3dpose/sim/mesh_body.hpp>
#include <ego3dpose/sim/texture.hpp>
#include <ego3dpose/sim/triangle_bvh.hpp>

namespace ego3dpose::sim {

// The world around the subject.
struct Environment {
  std::string name;  // "room_003" / "outdoor_007"
  bool indoor = true;
  Eigen::Vector2d room_min{-4, -4};  // wall positions (world x, y), metres
  Eigen::Vector2d room_max{4, 4};
  double wall_height_m = 3.0;
  cv::Mat floor_texture;  // CV_8UC3 RGB, square, power-of-two side
  cv::Mat wall_texture;
  double floor_tile_m = 1.0;  // metres one texture repeat covers
  double wall_tile_m = 1.5;
  Eigen::Vector3f sky_zenith{0.35f, 0.55f, 0.9f};
  Eigen::Vector3f sky_horizon{0.8f, 0.85f, 0.9f};
  Eigen::Vector3d sun_direction_world{0.3, 0.2, 0.93};  // towards the light, unit
  Eigen::Vector3f light_rgb{1.0f, 1.0f, 1.0f};
  float sun = 0.7f;
  float ambient = 0.4f;
  float vignette = 0.3f;  // relative darkening at the image-circle edge
};

// A random environment whose room contains `region_min..region_max` (the subject's path) with a
// margin. The same (seed, index) gives the same environment.
Environment random_environment(uint64_t seed, int index, const Eigen::Vector2d& region_min,
                               const Eigen::Vector2d& region_max);

// Per-pixel unit rays of one camera and the tiles used to cull capsules.
class CameraRays {
 public:
  explicit CameraRays(const CameraModel& camera, int tile_size = 16);

  const CameraModel& camera() const { return *camera_; }
  int width() const { return width_; }
  int height() const { return height_; }
  // Pixels whose ray the model maps (inside the image circle).
  size_t valid_pixels() const { return valid_count_; }

  struct Tile {
    int x0, y0, x1, y1;
    Eigen::Vector3f axis = Eigen::Vector3f::UnitZ();
    float half_angle = 0.0f;  // radians
    bool any_valid = false;
  };

  const std::vector<Eigen::Vector3f>& rays() const { return rays_; }
  const std::vector<float>& radius() const {
    return radius_;
  }  // r / image-circle radius; <0 invalid
  const std::vector<Tile>& tiles() const { return tiles_; }
  // Per pixel: the angle (radians) between its ray and its neighbours' (the larger of the two
  // directions), the ray's footprint per metre of distance; 0 outside the image circle.
  const std::vector<float>& pixel_angle() const { return pixel_angle_; }
  // CV_8UC1, 255 where a pixel has a ray (inside the image circle), else 0.
  cv::Mat mask() const;

 private:
  std::unique_ptr<CameraModel> camera_;
  int width_ = 0;
  int height_ = 0;
  size_t valid_count_ = 0;
  std::vector<Eigen::Vector3f> rays_;
  std::vector<float> radius_;
  std::vector<float> pixel_angle_;
  std::vector<Tile> tiles_;
};

// A mesh body posed for one frame, world frame, ready for ray casting: what the views show
// instead of the capsules when a mesh is given (the capsules still cast the floor shadows).
// With a `surface` (MakeHuman bodies), each triangle is drawn with its textured material
// instead (sim/texture.hpp), and triangles of alpha-tested materials (hair cards) let rays
// through where their texture is transparent.
struct PosedMesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3f> normals;
  const std::vector<std::array<uint32_t, 3>>* triangles = nullptr;
  std::vector<uint8_t> triangle_segment;   // MeshSegment
  std::vector<uint8_t> triangle_material;  // Material, from the subject's clothing
  const MeshSurface* surface = nullptr;    // parallel to the triangles; borrowed
  TriangleBvh bvh;
};

// Poses the body for a subject (its bone lengths come with the pose; its girth and clothing from
// the subject) and builds the BVH.
void pose_mesh(const MeshBody& body, const Subject& subject, const BodyPose& pose, PosedMesh& out);
// Poses a textured body (its look is `surface`, which must outlive `out`); `girth` as in
// MeshBody::pose.
void pose_mesh(const MeshBody& body, const MeshSurface& surface, double girth, const BodyPose& pose,
               PosedMesh& out);

// The nearest hit of a ray on the posed mesh that its surface does not let through: a hit on
// an alpha-tested material where the texture (at level of detail for a footprint of
// `footprint_per_m` radians, 0: the finest) is transparent is passed and the ray goes on; where
// skin or a shoe pokes through the clothes over it (a higher SurfaceMaterial::layer within about
// a centimetre behind), the clothes are the hit. With `roots`, only those BVH subtrees are
// searched (TriangleBvh::intersect).
bool intersect_mesh(const PosedMesh& mesh, const Eigen::Vector3f& origin,
                    const Eigen::Vector3f& direction, float t_min, float t_max,
                    TriangleBvh::Hit& hit, float footprint_per_m = 0.0f,
                    const std::vector<int>* roots = nullptr);

struct RenderInputs {
  Eigen::Isometry3d T_world_from_cam = Eigen::Isometry3d::Identity();
  const std::vector<Capsule>* capsules = nullptr;
  const PosedMesh* mesh = nullptr;  // when set, the body is this mesh
  const Subject* subject = nullptr;
  const Environment* environment = nullptr;
};

// Label value of background pixels in the label image (body pixels hold the capsule index, or the
// MeshSegment for a mesh body).
inline constexpr uint8_t kBackgroundLabel = 255;

// Renders one view into `bgr` (CV_8UC3, the camera's size) and, when given, `labels` (CV_8UC1).
void render_view(const CameraRays& rays, const RenderInputs& inputs, cv::Mat& bgr,
                 cv::Mat* labels = nullptr);

// First capsule hit by a ray from the camera origin (camera frame) nearer than `max_t`, or -1;
// `t` gets the distance. With `skip_containing`, capsules that contain that point are ignored
// (a joint's own body part does not occlude it).
int intersect_capsules(const std::vector<Capsule>& capsules_in_cam, const Eigen::Vector3d& ray,
                       double max_t, double& t, const Eigen::Vector3d* skip_containing = nullptr);

struct ViewGroundTruth {
  Eigen::Isometry3d T_world_from_cam = Eigen::Isometry3d::Identity();
  std::array<Eigen::Vector3d, 16> p_joint_in_cam;  // reference §1.1 order, metres
  std::array<Eigen::Vector2d, 16> pts2d;
  std::array<bool, 16> in_view{};   // in the model's field of view and inside the image
  std::array<bool, 16> occluded{};  // another body part lies between the camera and the joint
  Eigen::Vector3d p_pelvis_in_cam = Eigen::Vector3d::Zero();
  Eigen::Vector2d pelvis_2d = Eigen::Vector2d::Zero();
  bool visible(int j) const {
    return in_view[static_cast<size_t>(j)] && !occluded[static_cast<size_t>(j)];
  }
};

// Occlusion from the capsules, or from the mesh when given: a joint is occluded when the mesh lies
// between the camera and it, other than the flesh of its own segments around it.
ViewGroundTruth compute_ground_truth(const CameraModel& camera,
                                     const Eigen::Isometry3d& T_world_from_cam,
                                     const BodyPose& pose, const std::vector<Capsule>& capsules,
                                     const PosedMesh* mesh = nullptr);

// Photometric augmentation of a rendered 8-bit BGR image (in place).
struct AugmentOptions {
  double noise_std_max = 6.0;     // Gaussian pixel noise, 0..255 scale, drawn per image
  double blur_probability = 0.3;  // Gaussian blur with σ up to blur_sigma_max px
  double blur_sigma_max = 1.2;
  double exposure_range = 0.35;   // gain in [1 − r, 1 + r]
  double color_shift = 0.08;      // per-channel gain ± this
  double jpeg_probability = 0.4;  // JPEG round trip at quality 40..95
};
// Pixels where `mask` (CV_8UC1, optional) is 0 stay black.
void augment_image(cv::Mat& bgr, const AugmentOptions& options, std::mt19937_64& rng,
                   const cv::Mat* mask = nullptr);

}  // namespace ego3dpose::sim
