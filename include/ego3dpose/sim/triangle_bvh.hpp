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

  // How nodes are split: at the median centroid along the longest axis, or where a binned
  // surface-area estimate of the traversal cost is lowest (slower to build, faster to search
  // for meshes of overlapping layers such as clothes and hair over skin).
  enum class Split { kMedian, kSurfaceArea };
  void build(const std::vector<Eigen::Vector3f>& positions,
             const std::vector<std::array<uint32_t, 3>>& triangles, Split split = Split::kMedian);

  // The nearest hit with t_min < t < t_max along origin + t·direction.
  bool intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                 float t_max, Hit& hit) const;
  // The same, searching only the subtrees `roots` (node indices, at most kMaxRoots; the last
  // first, so put the nearest last): exact when they hold every triangle the ray can hit (see
  // cut()).
  bool intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                 float t_max, Hit& hit, const std::vector<int>& roots) const;
  // Whether anything lies on the segment t_min < t < t_max.
  bool occluded(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                float t_max) const;

  // Subtrees that together hold every triangle once: about `count` of them (at most kMaxRoots,
  // fewer for a small tree), the largest split first. A ray that misses a subtree's bounds
  // cannot hit its triangles, so a bundle of rays (an image tile) need only search the subtrees
  // whose bounds it meets.
  static constexpr int kMaxRoots = 256;
  std::vector<int> cut(int count) const;
  // A node's bounding sphere (around its box).
  void node_sphere(int node, Eigen::Vector3f& centre, float& radius) const;

  size_t triangle_count() const { return order_.size(); }
  size_t node_count() const { return nodes_.size(); }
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
  // Partitions order_[begin, end) at the cheapest surface-area split; the split index, or −1.
  int surface_area_split(int begin, int end, const Eigen::Vector3f& clo, const Eigen::Vector3f& chi,
                         const std::vector<Eigen::Vector3f>& lo,
                         const std::vector<Eigen::Vector3f>& hi,
                         const std::vector<Eigen::Vector3f>& centroid);
  template <bool kAnyHit>
  bool traverse(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_min,
                float t_max, Hit* hit, const int* roots, int root_count) const;

  std::vector<Node> nodes_;
  std::vector<int> order_;           // triangle indices, leaf by leaf
  std::vector<Triangle> triangles_;  // in order_'s order
};

}  // namespace ego3dpose::sim
