#include "sculptor/core/self_intersection.hpp"

#include "sculptor/core/geometry.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>

namespace sculptor {
namespace {

using Eigen::Vector3d;

// 2D segment test (inclusive) for the coplanar case.
bool segments_cross_2d(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                       const Eigen::Vector2d& d) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
  };
  auto on_segment = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return std::min(p.x(), q.x()) <= r.x() && r.x() <= std::max(p.x(), q.x()) && std::min(p.y(), q.y()) <= r.y() &&
           r.y() <= std::max(p.y(), q.y());
  };
  const double d1 = orient(c, d, a), d2 = orient(c, d, b), d3 = orient(a, b, c), d4 = orient(a, b, d);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  return (d1 == 0 && on_segment(c, d, a)) || (d2 == 0 && on_segment(c, d, b)) || (d3 == 0 && on_segment(a, b, c)) ||
         (d4 == 0 && on_segment(a, b, d));
}

bool point_in_triangle_2d(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                          const Eigen::Vector2d& c) {
  auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  const double s0 = cross(b - a, p - a), s1 = cross(c - b, p - b), s2 = cross(a - c, p - c);
  return (s0 >= 0 && s1 >= 0 && s2 >= 0) || (s0 <= 0 && s1 <= 0 && s2 <= 0);
}

bool coplanar_intersect(const Vector3d& n, const std::array<Vector3d, 3>& p, const std::array<Vector3d, 3>& q) {
  // Project onto the axis plane where the triangles are largest.
  int drop = 0;
  n.cwiseAbs().maxCoeff(&drop);
  const int i0 = drop == 0 ? 1 : 0, i1 = drop == 2 ? 1 : 2;
  std::array<Eigen::Vector2d, 3> a, b;
  for (int k = 0; k < 3; ++k) {
    a[k] = Eigen::Vector2d(p[k](i0), p[k](i1));
    b[k] = Eigen::Vector2d(q[k](i0), q[k](i1));
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (segments_cross_2d(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3])) return true;
  return point_in_triangle_2d(a[0], b[0], b[1], b[2]) || point_in_triangle_2d(b[0], a[0], a[1], a[2]);
}

// Signed distances (times |n|) of a triangle's corners to the other's plane, snapped to 0 within
// a relative tolerance; false when all three lie strictly on one side.
bool plane_distances(const Vector3d& n, double d, const std::array<Vector3d, 3>& t, double scale,
                     std::array<double, 3>& dist) {
  const double eps = 1e-12 * n.norm() * scale;
  for (int k = 0; k < 3; ++k) {
    dist[k] = n.dot(t[k]) + d;
    if (std::abs(dist[k]) < eps) dist[k] = 0.0;
  }
  return !((dist[0] > 0 && dist[1] > 0 && dist[2] > 0) || (dist[0] < 0 && dist[1] < 0 && dist[2] < 0));
}

// The interval of the line L = plane(p) /\ plane(q) that triangle t covers, along L's
// projection values proj[k]; false when t is coplanar (all distances 0).
bool interval(const std::array<double, 3>& proj, const std::array<double, 3>& dist, double& lo, double& hi) {
  auto isect = [&](int a, int b, int c) {  // a alone on its side
    const double t0 = proj[a] + (proj[b] - proj[a]) * dist[a] / (dist[a] - dist[b]);
    const double t1 = proj[a] + (proj[c] - proj[a]) * dist[a] / (dist[a] - dist[c]);
    lo = std::min(t0, t1);
    hi = std::max(t0, t1);
  };
  const double d0 = dist[0], d1 = dist[1], d2 = dist[2];
  if (d0 * d1 > 0) isect(2, 0, 1);
  else if (d0 * d2 > 0) isect(1, 0, 2);
  else if (d1 * d2 > 0 || d0 != 0) isect(0, 1, 2);
  else if (d1 != 0) isect(1, 0, 2);
  else if (d2 != 0) isect(2, 0, 1);
  else return false;
  return true;
}

struct Box {
  Vector3d lo, hi;
  bool overlaps(const Box& o) const {
    return (lo.array() <= o.hi.array()).all() && (o.lo.array() <= hi.array()).all();
  }
};

struct Node {
  Box box;
  int left = -1, right = -1, first = 0, count = 0;
};

}  // namespace

bool triangles_intersect(const Vector3d& p0, const Vector3d& p1, const Vector3d& p2, const Vector3d& q0,
                         const Vector3d& q1, const Vector3d& q2) {
  const std::array<Vector3d, 3> p{p0, p1, p2}, q{q0, q1, q2};
  const double scale = std::max({(p1 - p0).norm(), (p2 - p0).norm(), (q1 - q0).norm(), (q2 - q0).norm(), 1e-300});
  const Vector3d n1 = (p1 - p0).cross(p2 - p0);
  std::array<double, 3> dq{}, dp{};
  if (!plane_distances(n1, -n1.dot(p0), q, scale, dq)) return false;
  const Vector3d n2 = (q1 - q0).cross(q2 - q0);
  if (!plane_distances(n2, -n2.dot(q0), p, scale, dp)) return false;
  const Vector3d dir = n1.cross(n2);
  int axis = 0;
  dir.cwiseAbs().maxCoeff(&axis);
  const std::array<double, 3> pp{p0(axis), p1(axis), p2(axis)}, qq{q0(axis), q1(axis), q2(axis)};
  double a0 = 0, a1 = 0, b0 = 0, b1 = 0;
  if (!interval(pp, dp, a0, a1)) return coplanar_intersect(n1, p, q);
  if (!interval(qq, dq, b0, b1)) return coplanar_intersect(n1, p, q);
  return !(a1 < b0 || b1 < a0);
}

std::vector<std::pair<int, int>> self_intersecting_pairs(const TriMesh& mesh, int max_pairs) {
  const auto& V = mesh.V;
  const auto& F = mesh.F;
  const int m = static_cast<int>(F.rows());
  std::vector<std::pair<int, int>> pairs;
  if (m < 2) return pairs;
  std::vector<Box> boxes(static_cast<size_t>(m));
  std::vector<Vector3d> centre(static_cast<size_t>(m));
  for (int f = 0; f < m; ++f) {
    Box b{V.row(F(f, 0)).transpose(), V.row(F(f, 0)).transpose()};
    for (int k = 1; k < 3; ++k) {
      b.lo = b.lo.cwiseMin(V.row(F(f, k)).transpose());
      b.hi = b.hi.cwiseMax(V.row(F(f, k)).transpose());
    }
    boxes[static_cast<size_t>(f)] = b;
    centre[static_cast<size_t>(f)] = 0.5 * (b.lo + b.hi);
  }
  // Median-split AABB tree, leaves of up to 4 triangles.
  std::vector<int> order(static_cast<size_t>(m));
  for (int f = 0; f < m; ++f) order[static_cast<size_t>(f)] = f;
  std::vector<Node> nodes;
  nodes.reserve(static_cast<size_t>(2 * m));
  auto build = [&](auto&& self, int first, int count) -> int {
    const int id = static_cast<int>(nodes.size());
    nodes.emplace_back();
    Box b = boxes[static_cast<size_t>(order[static_cast<size_t>(first)])];
    for (int i = first + 1; i < first + count; ++i) {
      const Box& o = boxes[static_cast<size_t>(order[static_cast<size_t>(i)])];
      b.lo = b.lo.cwiseMin(o.lo);
      b.hi = b.hi.cwiseMax(o.hi);
    }
    nodes[static_cast<size_t>(id)].box = b;
    if (count <= 4) {
      nodes[static_cast<size_t>(id)].first = first;
      nodes[static_cast<size_t>(id)].count = count;
      return id;
    }
    int axis = 0;
    (b.hi - b.lo).maxCoeff(&axis);
    const int half = count / 2;
    std::nth_element(order.begin() + first, order.begin() + first + half, order.begin() + first + count,
                     [&](int x, int y) { return centre[static_cast<size_t>(x)](axis) < centre[static_cast<size_t>(y)](axis); });
    const int l = self(self, first, half);
    const int r = self(self, first + half, count - half);
    nodes[static_cast<size_t>(id)].left = l;
    nodes[static_cast<size_t>(id)].right = r;
    return id;
  };
  build(build, 0, m);

  std::vector<std::vector<std::pair<int, int>>> found(static_cast<size_t>(m));
#pragma omp parallel for schedule(dynamic, 256)
  for (int i = 0; i < m; ++i) {
    const Box& bi = boxes[static_cast<size_t>(i)];
    const Eigen::Vector3i fi = F.row(i);
    std::vector<int> stack{0};
    while (!stack.empty()) {
      const Node& nd = nodes[static_cast<size_t>(stack.back())];
      stack.pop_back();
      if (!nd.box.overlaps(bi)) continue;
      if (nd.left >= 0) {
        stack.push_back(nd.left);
        stack.push_back(nd.right);
        continue;
      }
      for (int k = nd.first; k < nd.first + nd.count; ++k) {
        const int j = order[static_cast<size_t>(k)];
        if (j <= i || !boxes[static_cast<size_t>(j)].overlaps(bi)) continue;
        bool shared = false;
        for (int a = 0; a < 3 && !shared; ++a)
          for (int b = 0; b < 3; ++b)
            if (fi(a) == F(j, b)) shared = true;
        if (shared) continue;
        if (triangles_intersect(V.row(fi(0)).transpose(), V.row(fi(1)).transpose(), V.row(fi(2)).transpose(),
                                V.row(F(j, 0)).transpose(), V.row(F(j, 1)).transpose(), V.row(F(j, 2)).transpose()))
          found[static_cast<size_t>(i)].emplace_back(i, j);
      }
    }
    std::sort(found[static_cast<size_t>(i)].begin(), found[static_cast<size_t>(i)].end());
  }
  for (const auto& f : found)
    for (const auto& p : f) {
      if (max_pairs >= 0 && static_cast<int>(pairs.size()) >= max_pairs) return pairs;
      pairs.push_back(p);
    }
  return pairs;
}

int count_self_intersections(const TriMesh& mesh) {
  return static_cast<int>(self_intersecting_pairs(mesh).size());
}

SeparationReport separate_self_intersections(TriMesh& mesh, double step_mm, int max_steps) {
  SeparationReport r;
  const Eigen::MatrixX3d start = mesh.V;
  for (;; ++r.steps) {
    const auto pairs = self_intersecting_pairs(mesh);
    if (r.steps == 0) r.pairs_first = static_cast<int>(pairs.size());
    r.pairs_left = static_cast<int>(pairs.size());
    if (pairs.empty() || r.steps >= max_steps) break;
    const Eigen::MatrixX3d n = per_vertex_normals(mesh.V, mesh.F);
    std::vector<char> move(static_cast<size_t>(mesh.V.rows()), 0);
    for (const auto& [a, b] : pairs)
      for (int k = 0; k < 3; ++k) move[static_cast<size_t>(mesh.F(a, k))] = move[static_cast<size_t>(mesh.F(b, k))] = 1;
    for (Eigen::Index v = 0; v < mesh.V.rows(); ++v)
      if (move[static_cast<size_t>(v)]) mesh.V.row(v) -= step_mm * n.row(v);
  }
  r.max_move_mm = std::sqrt((mesh.V - start).rowwise().squaredNorm().maxCoeff());
  return r;
}

}  // namespace sculptor
