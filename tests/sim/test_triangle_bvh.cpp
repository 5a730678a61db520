// The triangle BVH finds exactly what testing every triangle finds: the nearest hit (distance and
// triangle) and whether a segment is blocked, for rays at and around a human mesh.
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <ego3dpose/sim/gltf.hpp>
#include <ego3dpose/sim/triangle_bvh.hpp>

namespace ego3dpose::sim {
namespace {

// Every triangle, Möller–Trumbore in double precision.
double brute_force(const SkinnedMesh& mesh, const Eigen::Vector3f& o, const Eigen::Vector3f& d,
                   int& triangle) {
  double best = 1e30;
  triangle = -1;
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const Eigen::Vector3d a = mesh.positions[mesh.triangles[i][0]].cast<double>();
    const Eigen::Vector3d e1 = mesh.positions[mesh.triangles[i][1]].cast<double>() - a;
    const Eigen::Vector3d e2 = mesh.positions[mesh.triangles[i][2]].cast<double>() - a;
    const Eigen::Vector3d dd = d.cast<double>();
    const Eigen::Vector3d p = dd.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-15) continue;
    const Eigen::Vector3d s = o.cast<double>() - a;
    const double u = s.dot(p) / det;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = dd.dot(q) / det;
    const double t = e2.dot(q) / det;
    if (u < 0 || v < 0 || u + v > 1 || t <= 1e-6 || t >= best) continue;
    best = t;
    triangle = static_cast<int>(i);
  }
  return best;
}

TEST(TriangleBvh, FindsWhatTestingEveryTriangleFinds) {
  const SkinnedMesh mesh =
      load_glb(std::string(EGO3DPOSE_SHARED_DIR) + "/data/body/human-male.glb");
  TriangleBvh bvh;
  bvh.build(mesh.positions, mesh.triangles);
  EXPECT_EQ(bvh.triangle_count(), mesh.triangles.size());
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  int hits = 0, agreed = 0;
  constexpr int kRays = 1500;
  for (int r = 0; r < kRays; ++r) {
    // From a sphere around the body towards a point on it, so most rays hit.
    const Eigen::Vector3f target(0.1f * u(rng), 0.9f * u(rng), 0.9f + 0.9f * u(rng));
    const Eigen::Vector3f origin =
        target + 2.0f * Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3f d = (target - origin).normalized();
    int expected_triangle = -1;
    const double expected = brute_force(mesh, origin, d, expected_triangle);
    TriangleBvh::Hit hit;
    const bool found = bvh.intersect(origin, d, 1e-6f, 1e30f, hit);
    ASSERT_EQ(found, expected_triangle >= 0) << "ray " << r;
    EXPECT_EQ(bvh.occluded(origin, d, 1e-6f, 1e30f), found);
    if (!found) continue;
    ++hits;
    EXPECT_NEAR(hit.t, expected, 1e-4);
    agreed += hit.triangle == expected_triangle;
    // A segment that ends before the hit is clear.
    EXPECT_FALSE(bvh.occluded(origin, d, 1e-6f, static_cast<float>(expected) - 1e-3f));
  }
  EXPECT_GT(hits, kRays / 4);
  EXPECT_GE(agreed, hits - 2);  // ties at shared edges may name either triangle
}

// The surface-area split finds the same hits, and so does a search of a cut's subtrees: all of
// them, or (as the renderer culls per tile) those whose bounding spheres the ray comes near.
TEST(TriangleBvh, SurfaceAreaSplitsAndSubtreeSearchesFindTheSameHits) {
  const SkinnedMesh mesh =
      load_glb(std::string(EGO3DPOSE_SHARED_DIR) + "/data/body/human-female.glb");
  TriangleBvh median, sah;
  median.build(mesh.positions, mesh.triangles);
  sah.build(mesh.positions, mesh.triangles, TriangleBvh::Split::kSurfaceArea);
  EXPECT_EQ(sah.triangle_count(), mesh.triangles.size());
  const std::vector<int> cut = sah.cut(100);
  EXPECT_EQ(cut.size(), 100u);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  int hits = 0;
  for (int r = 0; r < 1000; ++r) {
    const Eigen::Vector3f target(0.1f * u(rng), 0.9f * u(rng), 0.9f + 0.9f * u(rng));
    const Eigen::Vector3f origin =
        target + 2.0f * Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3f d = (target - origin).normalized();
    TriangleBvh::Hit a, b, c, e;
    const bool found = median.intersect(origin, d, 1e-6f, 1e30f, a);
    ASSERT_EQ(sah.intersect(origin, d, 1e-6f, 1e30f, b), found) << "ray " << r;
    ASSERT_EQ(sah.intersect(origin, d, 1e-6f, 1e30f, c, cut), found) << "ray " << r;
    std::vector<int> near;
    for (int node : cut) {
      Eigen::Vector3f centre;
      float radius = 0.0f;
      sah.node_sphere(node, centre, radius);
      const Eigen::Vector3f to = centre - origin;
      if ((to - to.dot(d) * d).norm() <= radius) near.push_back(node);
    }
    ASSERT_EQ(sah.intersect(origin, d, 1e-6f, 1e30f, e, near), found) << "ray " << r;
    if (!found) continue;
    ++hits;
    EXPECT_NEAR(b.t, a.t, 1e-5f);
    EXPECT_NEAR(c.t, a.t, 1e-5f);
    EXPECT_NEAR(e.t, a.t, 1e-5f);
  }
  EXPECT_GT(hits, 250);
}

}  // namespace
}  // namespace ego3dpose::sim
