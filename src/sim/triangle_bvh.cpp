#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include <ego3dpose/sim/triangle_bvh.hpp>

namespace ego3dpose::sim {
namespace {

constexpr int kLeafSize = 4;
constexpr int kMaxDepth = 64;

// Slab test of a ray against a box; the entry distance in `t_enter`.
inline bool hits_box(const Eigen::Vector3f& origin, const Eigen::Vector3f& inverse,
                     const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float t_min, float t_max,
                     float& t_enter) {
  const Eigen::Vector3f a = (lo - origin).cwiseProduct(inverse);
  const Eigen::Vector3f b = (hi - origin).cwiseProduct(inverse);
  const float enter = std::max(t_min, a.cwiseMin(b).maxCoeff());
  const float leave = std::min(t_max, a.cwiseMax(b).minCoeff());
  t_enter = enter;
  return enter <= leave;
}

}  // namespace

void TriangleBvh::build(const std::vector<Eigen::Vector3f>& positions,
                        const std::vector<std::array<uint32_t, 3>>& triangles) {
  const size_t n = triangles.size();
  triangles_.resize(n);
  std::vector<Eigen::Vector3f> centroid(n), lo(n), hi(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& a = positions[triangles[i][0]];
    const Eigen::Vector3f& b = positions[triangles[i][1]];
    const Eigen::Vector3f& c = positions[triangles[i][2]];
    triangles_[i] = {a, b - a, c - a};
    lo[i] = a.cwiseMin(b).cwiseMin(c);
    hi[i] = a.cwiseMax(b).cwiseMax(c);
    centroid[i] = (a + b + c) / 3.0f;
  }
  order_.resize(n);
  for (size_t i = 0; i < n; ++i)
    order_[i] = static_cast<int>(i);
  nodes_.clear();
  nodes_.reserve(2 * n / kLeafSize + 2);
  if (n == 0) return;
  // Top-down, splitting each node at the median centroid along its box's longest axis.
  struct Task {
    int node, begin, end, depth;
  };
  std::vector<Task> stack{{0, 0, static_cast<int>(n), 0}};
  nodes_.push_back({});
  while (!stack.empty()) {
    const Task task = stack.back();
    stack.pop_back();
    Node& node = nodes_[static_cast<size_t>(task.node)];
    node.lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    node.hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    Eigen::Vector3f clo = node.lo, chi = node.hi;
    for (int i = task.begin; i < task.end; ++i) {
      const size_t t = static_cast<size_t>(order_[static_cast<size_t>(i)]);
      node.lo = node.lo.cwiseMin(lo[t]);
      node.hi = node.hi.cwiseMax(hi[t]);
      clo = clo.cwiseMin(centroid[t]);
      chi = chi.cwiseMax(centroid[t]);
    }
    const int count = task.end - task.begin;
    int axis = 0;
    (chi - clo).maxCoeff(&axis);
    if (count <= kLeafSize || task.depth >= kMaxDepth || chi[axis] - clo[axis] <= 0.0f) {
      node.first = task.begin;
      node.count = count;
      continue;
    }
    const int middle = task.begin + count / 2;
    std::nth_element(order_.begin() + task.begin, order_.begin() + middle,
                     order_.begin() + task.end, [&](int a, int b) {
                       return centroid[static_cast<size_t>(a)][axis] <
                              centroid[static_cast<size_t>(b)][axis];
                     });
    const int left = static_cast<int>(nodes_.size());
    node.first = left;
    node.count = 0;
    nodes_.push_back({});
    nodes_.push_back({});
    stack.push_back({left, task.begin, middle, task.depth + 1});
    stack.push_back({left + 1, middle, task.end, task.depth + 1});
  }
}

template <bool kAnyHit>
bool TriangleBvh::traverse(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                           float t_min, float t_max, Hit* hit) const {
  if (nodes_.empty()) return false;
  const Eigen::Vector3f inverse = direction.cwiseInverse();
  std::array<int, 2 * kMaxDepth + 2> stack;
  int top = 0;
  stack[static_cast<size_t>(top++)] = 0;
  bool found = false;
  float best = t_max;
  while (top > 0) {
    const Node& node = nodes_[static_cast<size_t>(stack[static_cast<size_t>(--top)])];
    float enter = 0.0f;
    if (!hits_box(origin, inverse, node.lo, node.hi, t_min, best, enter)) continue;
    if (node.count == 0) {
      // Nearer child last, so it is popped first.
      const Node& a = nodes_[static_cast<size_t>(node.first)];
      const Node& b = nodes_[static_cast<size_t>(node.first + 1)];
      float ea = 0.0f, eb = 0.0f;
      const bool ha = hits_box(origin, inverse, a.lo, a.hi, t_min, best, ea);
      const bool hb = hits_box(origin, inverse, b.lo, b.hi, t_min, best, eb);
      if (ha && hb) {
        stack[static_cast<size_t>(top++)] = ea < eb ? node.first + 1 : node.first;
        stack[static_cast<size_t>(top++)] = ea < eb ? node.first : node.first + 1;
      } else if (ha) {
        stack[static_cast<size_t>(top++)] = node.first;
      } else if (hb) {
        stack[static_cast<size_t>(top++)] = node.first + 1;
      }
      continue;
    }
    for (int i = node.first; i < node.first + node.count; ++i) {
      const int index = order_[static_cast<size_t>(i)];
      const Triangle& tri = triangles_[static_cast<size_t>(index)];
      // Möller–Trumbore.
      const Eigen::Vector3f p = direction.cross(tri.e2);
      const float det = tri.e1.dot(p);
      if (std::abs(det) < 1e-12f) continue;
      const float inv_det = 1.0f / det;
      const Eigen::Vector3f s = origin - tri.v0;
      const float u = s.dot(p) * inv_det;
      if (u < 0.0f || u > 1.0f) continue;
      const Eigen::Vector3f q = s.cross(tri.e1);
      const float v = direction.dot(q) * inv_det;
      if (v < 0.0f || u + v > 1.0f) continue;
      const float t = tri.e2.dot(q) * inv_det;
      if (t <= t_min || t >= best) continue;
      if constexpr (kAnyHit) return true;
      best = t;
      found = true;
      hit->t = t;
      hit->triangle = index;
      hit->u = u;
      hit->v = v;
    }
  }
  return found;
}

bool TriangleBvh::intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                            float t_min, float t_max, Hit& hit) const {
  return traverse<false>(origin, direction, t_min, t_max, &hit);
}

bool TriangleBvh::occluded(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                           float t_min, float t_max) const {
  return traverse<true>(origin, direction, t_min, t_max, nullptr);
}

}  // namespace ego3dpose::sim
