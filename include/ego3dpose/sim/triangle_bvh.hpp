#pragma once
// A bounding volume hierarchy over triangles, for casting rays at a posed mesh body: rebuilt for
// every pose (a few milliseconds for the shared meshes' 14,000 triangles), then queried by every
// pixel's ray and every joint's visibility ray.
//
// Thread contract: build() is not thread-safe; after it, intersect() and occluded() are safe
// from several threads at once.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::sim {

class TriangleBvh {
 public:
  struct Hit {
    float t = 0.0f;
    int triangle = -1;
    float u = 0.0f, v = 0.0f;  // barycentric weights of the triangle's second and third vertex
  };

  void build(const std::vector<Eigen::Vector3f>& positions,
             const std::vector<std::array<uint32_t, 3>>& triangles);

  // The nearest hit with t_min < t < t_max along origin + t·direction.
  bool intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                 float t_max, Hit& hit) const;
  // Whether anything lies on the segment t_min < t < t_max.
  bool occluded(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                float t_max) const;

  size_t triangle_count() const { return order_.size(); }
  Eigen::Vector3f bounds_min() const {
    return nodes_.empty() ? Eigen::Vector3f::Zero() : nodes_[0].lo;
  }
  Eigen::Vector3f bounds_max() const {
    return nodes_.empty() ? Eigen::Vector3f::Zero() : nodes_[0].hi;
  }

 private:
  struct Node {
    Eigen::Vector3f lo = Eigen::Vector3f::Zero();
    Eigen::Vector3f hi = Eigen::Vector3f::Zero();
    int first = 0;  // leaf: first index into order_; inner: index of the left child
    int count = 0;  // leaf: triangles; 0 for inner nodes (the right child is first + 1)
  };
  struct Triangle {
    Eigen::Vector3f v0, e1, e2;
  };
  template <bool kAnyHit>
  bool traverse(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                float t_max, Hit* hit) const;

  std::vector<Node> nodes_;
  std::vector<int> order_;  // triangle indices, leaf by leaf
  std::vector<Triangle> triangles_;
};

}  // namespace ego3dpose::sim
