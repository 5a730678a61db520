#include <ego3dpose/core/camera.hpp>

#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "support/unrealego_fixture.hpp"

namespace ego3dpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Reference §3.2 test vectors (code convention), points in cm (the model is scale-free).
TEST(OcamCamera, ReproducesUnrealEgoGoldenVectors) {
  const OcamCamera camera(test::unrealego_params());
  struct Case {
    Eigen::Vector3d p;
    Eigen::Vector2d uv;
  };
  const std::vector<Case> cases = {
      {{10, 20, 30}, {648.086878, 785.533435}},  {{30, 40, 20}, {797.845260, 893.744377}},
      {{-25, 60, 80}, {386.365412, 809.957206}}, {{30, -5, 10}, {995.005204, 430.452805}},
      {{0, 0, 50}, {510.873011, 511.118339}},
  };
  for (const auto& c : cases) {
    const Projection proj = camera.project(c.p);
    EXPECT_NEAR(proj.pixel.x(), c.uv.x(), 1e-5) << c.p.transpose();
    EXPECT_NEAR(proj.pixel.y(), c.uv.y(), 1e-5) << c.p.transpose();
  }
}

TEST(OcamCamera, ImageCircleEdgeIsAt78Point7Degrees) {
  const OcamCamera camera(test::unrealego_params());
  // Reference §3.1: ρ = 512 px at 78.7° off-axis.
  EXPECT_NEAR(camera.max_incidence_angle() * 180 / kPi, 78.7, 0.05);
  const double inside = 78.0 * kPi / 180, outside = 79.5 * kPi / 180;
  EXPECT_TRUE(camera.project({std::sin(inside), 0, std::cos(inside)}).valid);
  EXPECT_FALSE(camera.project({std::sin(outside), 0, std::cos(outside)}).valid);
  EXPECT_FALSE(camera.project({0, 0, -1}).valid);
}

TEST(OcamCamera, UnprojectReturnsOpenCvRays) {
  const OcamCamera camera(test::unrealego_params());
  // The reference's cam2world gives (0.2673, 0.5345, -0.8018) for this pixel because it does not
  // undo UnrealEgo's axis flip; we return the OpenCV ray of the point (10, 20, 30).
  const Eigen::Vector3d ray = camera.unproject({648.086878, 785.533435});
  EXPECT_NEAR(ray.x(), 0.2673, 1e-4);
  EXPECT_NEAR(ray.y(), 0.5345, 1e-4);
  EXPECT_NEAR(ray.z(), 0.8018, 1e-4);
}

// Every pixel of a grid over the image circle: project(unproject(px)) == px.
template <typename Camera>
double worst_round_trip_px(const Camera& camera, double radius) {
  const Eigen::Vector2d c = camera.principal_point();
  double worst = 0.0;
  for (double dy = -radius; dy <= radius; dy += radius / 20) {
    for (double dx = -radius; dx <= radius; dx += radius / 20) {
      if (std::hypot(dx, dy) > radius) continue;
      const Eigen::Vector2d px = c + Eigen::Vector2d(dx, dy);
      const Eigen::Vector3d ray = camera.unproject(px);
      EXPECT_NEAR(ray.norm(), 1.0, 1e-9);
      worst = std::max(worst, (camera.project(ray * 2.5).pixel - px).norm());
    }
  }
  return worst;
}

TEST(OcamCamera, RoundTripsOverTheImageCircle) {
  const OcamCamera camera(test::unrealego_params());
  EXPECT_LT(worst_round_trip_px(camera, 511.0), 1e-3);
  auto p = test::unrealego_params();
  p.convention = OcamCamera::Convention::kOCamCalib;
  EXPECT_LT(worst_round_trip_px(OcamCamera(p), 511.0), 1e-3);
}

KannalaBrandtCamera::Params kb_params() {
  KannalaBrandtCamera::Params p;
  p.width = 1280;
  p.height = 1024;
  p.fx = 305.2;
  p.fy = 306.1;
  p.cx = 641.7;
  p.cy = 509.4;
  p.skew = 0.0013;
  p.k1 = 0.021;
  p.k2 = -0.0073;
  p.k3 = 0.0009;
  p.k4 = -0.00011;
  p.image_circle_radius = 500;
  return p;
}

TEST(KannalaBrandtCamera, RoundTripsOverTheImageCircle) {
  const KannalaBrandtCamera camera(kb_params());
  EXPECT_GT(camera.max_incidence_angle(), kPi / 2);  // a > 180° lens
  EXPECT_LT(worst_round_trip_px(camera, 499.0), 1e-3);
}

TEST(KannalaBrandtCamera, MatchesOpenCvFisheyeProjectPoints) {
  const auto p = kb_params();
  const KannalaBrandtCamera camera(p);
  std::vector<cv::Point3d> points;
  for (double x = -2.0; x <= 2.0; x += 0.37) {
    for (double y = -1.5; y <= 1.5; y += 0.41) points.emplace_back(x, y, 0.8);
  }
  points.emplace_back(0.0, 0.0, 1.0);
  std::vector<cv::Point2d> expected;
  const cv::Matx33d K(p.fx, p.fx * p.skew, p.cx, 0, p.fy, p.cy, 0, 0, 1);
  const cv::Vec4d D(p.k1, p.k2, p.k3, p.k4);
  cv::fisheye::projectPoints(points, expected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D,
                             p.skew);
  for (size_t i = 0; i < points.size(); ++i) {
    const auto proj = camera.project({points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(proj.pixel.x(), expected[i].x, 1e-6) << i;
    EXPECT_NEAR(proj.pixel.y(), expected[i].y, 1e-6) << i;
  }
}

TEST(KannalaBrandtCamera, MapsRaysBehindTheImagePlane) {
  const KannalaBrandtCamera camera(kb_params());
  // 92° off-axis: cv::fisheye cannot (it uses atan(r)), a 190° lens must.
  const double a = 92.0 * kPi / 180;
  const auto proj = camera.project({std::sin(a), 0, std::cos(a)});
  EXPECT_TRUE(proj.valid);
  EXPECT_GT(proj.pixel.x(), kb_params().cx + 0.9 * 500 * 0.92);
  EXPECT_NEAR(camera.unproject(proj.pixel).z(), std::cos(a), 1e-9);
}

// transformed(t) must commute with mapping pixels through t, for crops, scales and mirrors.
template <typename Camera>
void expect_transform_consistent(const Camera& camera) {
  const PixelTransform t{-0.25, 0.25, 255.0 + 0.25 * 128.5, -0.375};
  const auto moved = camera.transformed(t, 256, 256);
  for (double x = -1.0; x <= 1.0; x += 0.25) {
    for (double y = -1.0; y <= 1.0; y += 0.25) {
      const Eigen::Vector3d p(x, y, 0.6);
      const Eigen::Vector2d expected = t.apply(camera.project(p).pixel);
      EXPECT_LT((moved->project(p).pixel - expected).norm(), 1e-9);
      EXPECT_LT((moved->unproject(expected) - p.normalized()).norm(), 1e-6);
    }
  }
  EXPECT_LT((moved->principal_point() - t.apply(camera.principal_point())).norm(), 1e-9);
}

TEST(CameraModel, TransformedModelsCommuteWithPixelMaps) {
  expect_transform_consistent(OcamCamera(test::unrealego_params()));
  expect_transform_consistent(KannalaBrandtCamera(kb_params()));
}

TEST(CameraModel, RejectsDegenerateParameters) {
  auto p = kb_params();
  p.fx = 0;
  EXPECT_THROW(KannalaBrandtCamera{p}, std::invalid_argument);
  auto q = test::unrealego_params();
  q.poly_world2cam.clear();
  EXPECT_THROW(OcamCamera{q}, std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
