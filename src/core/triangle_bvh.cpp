#include "sculptor/core/triangle_bvh.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor {
namespace {

constexpr int kLeafSize = 4;

double box_distance_sq(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                       const Eigen::Vector3d& hi) {
  return (lo - p).cwiseMax(p - hi).cwiseMax(0.0).squaredNorm();
}

// Whether the ray p + s d, s >= 0, meets the box (slab test; inv = 1/d, inf for d_i = 0).
bool ray_hits_box(const Eigen::Vector3d& p, const Eigen::Vector3d& inv, const Eigen::Vector3d& lo,
                  const Eigen::Vector3d& hi) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    double a = (lo(i) - p(i)) * inv(i), b = (hi(i) - p(i)) * inv(i);
    if (std::isnan(a) || std::isnan(b)) {  // d_i = 0 and p_i on a slab plane
      if (p(i) < lo(i) || p(i) > hi(i)) return false;
      continue;
    }
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

// Moller-Trumbore: +1 when the ray leaves through the triangle (d . n > 0, n = (b-a) x (c-a)),
// -1 when it enters, 0 when it misses.
int ray_crossing(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
                 const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  const Eigen::Vector3d q = d.cross(e2);
  const double det = e1.dot(q);  // = -d . (e1 x e2)
  if (det == 0.0) return 0;
  const double inv = 1.0 / det;
  const Eigen::Vector3d s = p - a;
  const double u = s.dot(q) * inv;
  if (u < 0.0 || u > 1.0) return 0;
  const Eigen::Vector3d r = s.cross(e1);
  const double v = d.dot(r) * inv;
  if (v < 0.0 || u + v > 1.0) return 0;
  if (e2.dot(r) * inv <= 0.0) return 0;  // behind p
  return det < 0.0 ? 1 : -1;
}

}  // namespace

TriangleBvh::TriangleBvh(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F) : V_(V), F_(F) {
  SCULPTOR_CHECK(V.allFinite(), InvalidArgument, "TriangleBvh: vertices are not finite");
  SCULPTOR_CHECK(F.size() == 0 || (F.minCoeff() >= 0 && F.maxCoeff() < V.rows()), InvalidArgument,
                 "TriangleBvh: triangle indices outside [0, {})", V.rows());
  const int m = static_cast<int>(F.rows());
  tri_.resize(static_cast<std::size_t>(m));
  std::vector<Eigen::Vector3d> centroids(static_cast<std::size_t>(m));
  for (int f = 0; f < m; ++f) {
    tri_[static_cast<std::size_t>(f)] = f;
    centroids[static_cast<std::size_t>(f)] =
        (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))).transpose() / 3.0;
  }
  nodes_.reserve(static_cast<std::size_t>(2 * (m / kLeafSize + 1)));
  if (m > 0) build(0, m, centroids);
}

int TriangleBvh::build(int first, int count, std::vector<Eigen::Vector3d>& centroids) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo, clo = lo, chi = -lo;
  for (int i = first; i < first + count; ++i) {
    const int f = tri_[static_cast<std::size_t>(i)];
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(V_.row(F_(f, k)).transpose());
      hi = hi.cwiseMax(V_.row(F_(f, k)).transpose());
    }
    clo = clo.cwiseMin(centroids[static_cast<std::size_t>(f)]);
    chi = chi.cwiseMax(centroids[static_cast<std::size_t>(f)]);
  }
  nodes_[static_cast<std::size_t>(id)].lo = lo;
  nodes_[static_cast<std::size_t>(id)].hi = hi;
  if (count <= kLeafSize) {
    nodes_[static_cast<std::size_t>(id)].first = first;
    nodes_[static_cast<std::size_t>(id)].count = count;
    return id;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int half = count / 2;
  std::nth_element(tri_.begin() + first, tri_.begin() + first + half, tri_.begin() + first + count,
                   [&](int a, int b) {
                     return centroids[static_cast<std::size_t>(a)](axis) <
                            centroids[static_cast<std::size_t>(b)](axis);
                   });
  const int left = build(first, half, centroids);
  const int right = build(first + half, count - half, centroids);
  nodes_[static_cast<std::size_t>(id)].left = left;
  nodes_[static_cast<std::size_t>(id)].right = right;
  return id;
}

void TriangleBvh::refit(const Eigen::MatrixX3d& V) {
  SCULPTOR_CHECK(V.rows() == V_.rows() && V.allFinite(), InvalidArgument,
                 "TriangleBvh::refit: {} vertices (finite: {}), the hierarchy has {}", V.rows(),
                 V.allFinite(), V_.rows());
  V_ = V;
  // Children are created after their parent (build is pre-order): reverse order is bottom-up.
  for (auto n = static_cast<std::ptrdiff_t>(nodes_.size()) - 1; n >= 0; --n) {
    Node& node = nodes_[static_cast<std::size_t>(n)];
    if (node.left >= 0) {
      const Node& l = nodes_[static_cast<std::size_t>(node.left)];
      const Node& r = nodes_[static_cast<std::size_t>(node.right)];
      node.lo = l.lo.cwiseMin(r.lo);
      node.hi = l.hi.cwiseMax(r.hi);
      continue;
    }
    node.lo.setConstant(std::numeric_limits<double>::infinity());
    node.hi = -node.lo;
    for (int i = node.first; i < node.first + node.count; ++i) {
      const int f = tri_[static_cast<std::size_t>(i)];
      for (int k = 0; k < 3; ++k) {
        node.lo = node.lo.cwiseMin(V_.row(F_(f, k)).transpose());
        node.hi = node.hi.cwiseMax(V_.row(F_(f, k)).transpose());
      }
    }
  }
}

TriangleBvh::Closest TriangleBvh::closest_point(const Eigen::Vector3d& p,
                                                double max_distance) const {
  Closest best;
  if (nodes_.empty()) return best;
  double best_sq = max_distance * max_distance;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[static_cast<std::size_t>(stack[--top])];
    if (box_distance_sq(p, n.lo, n.hi) > best_sq) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int f = tri_[static_cast<std::size_t>(i)];
        Eigen::Vector3d bary;
        const Eigen::Vector3d q =
            closest_point_on_triangle(p, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
                                      V_.row(F_(f, 2)).transpose(), bary);
        const double d2 = (q - p).squaredNorm();
        if (d2 <= best_sq) {
          best_sq = d2;
          best.point = q;
          best.bary = bary;
          best.face = f;
        }
      }
      continue;
    }
    // Nearer child last, so that it is searched first.
    const Node& l = nodes_[static_cast<std::size_t>(n.left)];
    const Node& r = nodes_[static_cast<std::size_t>(n.right)];
    const bool left_first = box_distance_sq(p, l.lo, l.hi) <= box_distance_sq(p, r.lo, r.hi);
    stack[top++] = left_first ? n.right : n.left;
    stack[top++] = left_first ? n.left : n.right;
  }
  if (best.face >= 0) best.distance = std::sqrt(best_sq);
  return best;
}

int TriangleBvh::winding_number(const Eigen::Vector3d& p, const Eigen::Vector3d& dir) const {
  if (nodes_.empty()) return 0;
  const Eigen::Vector3d inv = dir.cwiseInverse();
  int w = 0;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[static_cast<std::size_t>(stack[--top])];
    if (!ray_hits_box(p, inv, n.lo, n.hi)) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int f = tri_[static_cast<std::size_t>(i)];
        w += ray_crossing(p, dir, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
                          V_.row(F_(f, 2)).transpose());
      }
      continue;
    }
    stack[top++] = n.left;
    stack[top++] = n.right;
  }
  return w;
}

bool TriangleBvh::inside(const Eigen::Vector3d& p) const {
  // Generic directions (no axis, no simple ratio: the meshes' grids and planes are axis-aligned).
  static const Eigen::Vector3d dirs[3] = {Eigen::Vector3d(0.5773, 0.6089, 0.5441).normalized(),
                                          Eigen::Vector3d(-0.7071, 0.1313, 0.6947).normalized(),
                                          Eigen::Vector3d(0.2134, -0.8941, 0.3937).normalized()};
  int votes = 0;
  for (const Eigen::Vector3d& d : dirs) votes += winding_number(p, d) >= 1 ? 1 : 0;
  return votes >= 2;
}

}  // namespace sculptor
