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
                        const std::vector<std::array<uint32_t, 3>>& triangles, Split split) {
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
  // Top-down, splitting each node at the median centroid along its box's longest axis, or at the
  // cheapest of the surface-area split's bin boundaries.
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
    int middle = -1;
    if (split == Split::kSurfaceArea)
      middle = surface_area_split(task.begin, task.end, clo, chi, lo, hi, centroid);
    if (middle <= task.begin || middle >= task.end) {
      middle = task.begin + count / 2;
      std::nth_element(order_.begin() + task.begin, order_.begin() + middle,
                       order_.begin() + task.end, [&](int a, int b) {
                         return centroid[static_cast<size_t>(a)][axis] <
                                centroid[static_cast<size_t>(b)][axis];
                       });
    }
    const int left = static_cast<int>(nodes_.size());
    node.first = left;
    node.count = 0;
    nodes_.push_back({});
    nodes_.push_back({});
    stack.push_back({left, task.begin, middle, task.depth + 1});
    stack.push_back({left + 1, middle, task.end, task.depth + 1});
  }
  // Leaf by leaf in memory, as traversal reads them.
  std::vector<Triangle> in_leaf_order(n);
  for (size_t i = 0; i < n; ++i)
    in_leaf_order[i] = triangles_[static_cast<size_t>(order_[i])];
  triangles_ = std::move(in_leaf_order);
}

int TriangleBvh::surface_area_split(int begin, int end, const Eigen::Vector3f& clo,
                                    const Eigen::Vector3f& chi,
                                    const std::vector<Eigen::Vector3f>& lo,
                                    const std::vector<Eigen::Vector3f>& hi,
                                    const std::vector<Eigen::Vector3f>& centroid) {
  constexpr int kBins = 12;
  struct Bin {
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    int count = 0;
  };
  const auto half_area = [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    const Eigen::Vector3f d = (b - a).cwiseMax(0.0f);
    return d.x() * d.y() + d.y() * d.z() + d.z() * d.x();
  };
  const auto bin_of = [&](int t, int axis, float scale) {
    return std::min(kBins - 1,
                    static_cast<int>((centroid[static_cast<size_t>(t)][axis] - clo[axis]) * scale));
  };
  float best_cost = std::numeric_limits<float>::max();
  int best_axis = -1, best_bin = -1;
  // The longest axis only: a third of the binning, and nearly all of the gain.
  int longest = 0;
  (chi - clo).maxCoeff(&longest);
  for (int axis = longest; axis == longest; ++axis) {
    const float extent = chi[axis] - clo[axis];
    if (extent <= 0.0f) continue;
    const float scale = static_cast<float>(kBins) / extent;
    std::array<Bin, kBins> bins;
    for (int i = begin; i < end; ++i) {
      const int t = order_[static_cast<size_t>(i)];
      Bin& b = bins[static_cast<size_t>(bin_of(t, axis, scale))];
      b.lo = b.lo.cwiseMin(lo[static_cast<size_t>(t)]);
      b.hi = b.hi.cwiseMax(hi[static_cast<size_t>(t)]);
      ++b.count;
    }
    // Cost of splitting after bin s: area × count on each side.
    std::array<float, kBins> right_cost{};
    Bin acc;
    for (int s = kBins - 1; s > 0; --s) {
      const Bin& b = bins[static_cast<size_t>(s)];
      acc.lo = acc.lo.cwiseMin(b.lo);
      acc.hi = acc.hi.cwiseMax(b.hi);
      acc.count += b.count;
      right_cost[static_cast<size_t>(s - 1)] =
          acc.count > 0 ? half_area(acc.lo, acc.hi) * static_cast<float>(acc.count) : 0.0f;
    }
    acc = Bin();
    for (int s = 0; s < kBins - 1; ++s) {
      const Bin& b = bins[static_cast<size_t>(s)];
      acc.lo = acc.lo.cwiseMin(b.lo);
      acc.hi = acc.hi.cwiseMax(b.hi);
      acc.count += b.count;
      if (acc.count == 0 || acc.count == end - begin) continue;
      const float cost = half_area(acc.lo, acc.hi) * static_cast<float>(acc.count) +
                         right_cost[static_cast<size_t>(s)];
      if (cost < best_cost) {
        best_cost = cost;
        best_axis = axis;
        best_bin = s;
      }
    }
  }
  if (best_axis < 0) return -1;
  const float scale = static_cast<float>(kBins) / (chi[best_axis] - clo[best_axis]);
  const auto mid = std::partition(order_.begin() + begin, order_.begin() + end,
                                  [&](int t) { return bin_of(t, best_axis, scale) <= best_bin; });
  return static_cast<int>(mid - order_.begin());
}

template <bool kAnyHit>
bool TriangleBvh::traverse(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                           float t_min, float t_max, Hit* hit, const int* roots,
                           int root_count) const {
  if (nodes_.empty()) return false;
  const Eigen::Vector3f inverse = direction.cwiseInverse();
  // Each entry keeps the distance at which the ray enters its box, so a node whose box lies
  // beyond the nearest hit found since it was pushed is dropped without another test.
  struct Entry {
    int node;
    float enter;
  };
  std::array<Entry, 2 * kMaxDepth + 2 + kMaxRoots> stack;
  int top = 0;
  // In the given order: the last root is searched first.
  for (int r = 0; r < root_count; ++r) {
    const Node& node = nodes_[static_cast<size_t>(roots[r])];
    float enter = 0.0f;
    if (hits_box(origin, inverse, node.lo, node.hi, t_min, t_max, enter)) {
      stack[static_cast<size_t>(top++)] = {roots[r], enter};
    }
  }
  bool found = false;
  float best = t_max;
  while (top > 0) {
    const Entry entry = stack[static_cast<size_t>(--top)];
    if (entry.enter > best) continue;
    const Node& node = nodes_[static_cast<size_t>(entry.node)];
    if (node.count == 0) {
      // Nearer child last, so it is popped first.
      const Node& a = nodes_[static_cast<size_t>(node.first)];
      const Node& b = nodes_[static_cast<size_t>(node.first + 1)];
      float ea = 0.0f, eb = 0.0f;
      const bool ha = hits_box(origin, inverse, a.lo, a.hi, t_min, best, ea);
      const bool hb = hits_box(origin, inverse, b.lo, b.hi, t_min, best, eb);
      if (ha && hb) {
        if (ea < eb) {
          stack[static_cast<size_t>(top++)] = {node.first + 1, eb};
          stack[static_cast<size_t>(top++)] = {node.first, ea};
        } else {
          stack[static_cast<size_t>(top++)] = {node.first, ea};
          stack[static_cast<size_t>(top++)] = {node.first + 1, eb};
        }
      } else if (ha) {
        stack[static_cast<size_t>(top++)] = {node.first, ea};
      } else if (hb) {
        stack[static_cast<size_t>(top++)] = {node.first + 1, eb};
      }
      continue;
    }
    for (int i = node.first; i < node.first + node.count; ++i) {
      const Triangle& tri = triangles_[static_cast<size_t>(i)];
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
      hit->triangle = order_[static_cast<size_t>(i)];
      hit->u = u;
      hit->v = v;
    }
  }
  return found;
}

bool TriangleBvh::intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                            float t_min, float t_max, Hit& hit) const {
  const int root = 0;
  return traverse<false>(origin, direction, t_min, t_max, &hit, &root, 1);
}

bool TriangleBvh::intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                            float t_min, float t_max, Hit& hit,
                            const std::vector<int>& roots) const {
  return traverse<false>(origin, direction, t_min, t_max, &hit, roots.data(),
                         std::min(static_cast<int>(roots.size()), kMaxRoots));
}

bool TriangleBvh::occluded(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                           float t_min, float t_max) const {
  const int root = 0;
  return traverse<true>(origin, direction, t_min, t_max, nullptr, &root, 1);
}

std::vector<int> TriangleBvh::cut(int count) const {
  std::vector<int> out;
  if (nodes_.empty()) return out;
  count = std::clamp(count, 1, kMaxRoots);
  out.push_back(0);
  // Split the node with the most triangles until there are enough (or only leaves).
  std::vector<int> size(nodes_.size(), 0);
  for (size_t i = nodes_.size(); i-- > 0;) {
    const Node& n = nodes_[i];
    size[i] = n.count > 0
                  ? n.count
                  : size[static_cast<size_t>(n.first)] + size[static_cast<size_t>(n.first + 1)];
  }
  while (static_cast<int>(out.size()) < count) {
    int pick = -1;
    for (size_t k = 0; k < out.size(); ++k) {
      const int n = out[k];
      if (nodes_[static_cast<size_t>(n)].count == 0 &&
          (pick < 0 || size[static_cast<size_t>(n)] >
                           size[static_cast<size_t>(out[static_cast<size_t>(pick)])])) {
        pick = static_cast<int>(k);
      }
    }
    if (pick < 0) break;
    const int n = out[static_cast<size_t>(pick)];
    out[static_cast<size_t>(pick)] = nodes_[static_cast<size_t>(n)].first;
    out.push_back(nodes_[static_cast<size_t>(n)].first + 1);
  }
  return out;
}

void TriangleBvh::node_sphere(int node, Eigen::Vector3f& centre, float& radius) const {
  const Node& n = nodes_.at(static_cast<size_t>(node));
  centre = 0.5f * (n.lo + n.hi);
  radius = 0.5f * (n.hi - n.lo).norm();
}

}  // namespace ego3dpose::sim
