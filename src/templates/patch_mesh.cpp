#include "patch_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include <Eigen/SparseCholesky>

#include "sculptor/core/error.hpp"

namespace sculptor::templates::detail {
namespace {

using Eigen::Vector2d;

double orient(const Vector2d& a, const Vector2d& b, const Vector2d& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

// > 0 when d lies inside the circumcircle of counter-clockwise (a, b, c).
double incircle(const Vector2d& a, const Vector2d& b, const Vector2d& c, const Vector2d& d) {
  const Vector2d p = a - d, q = b - d, r = c - d;
  return p.squaredNorm() * (q.x() * r.y() - r.x() * q.y()) - q.squaredNorm() * (p.x() * r.y() - r.x() * p.y()) +
         r.squaredNorm() * (p.x() * q.y() - q.x() * p.y());
}

double min_angle(const Vector2d& a, const Vector2d& b, const Vector2d& c) {
  auto ang = [](const Vector2d& o, const Vector2d& u, const Vector2d& v) {
    const Vector2d x = u - o, y = v - o;
    return std::atan2(std::abs(x.x() * y.y() - x.y() * y.x()), x.dot(y));
  };
  return std::min({ang(a, b, c), ang(b, c, a), ang(c, a, b)});
}

long long edge_key(int a, int b) { return (static_cast<long long>(a) << 32) | static_cast<unsigned>(b); }

// Lawson flips until every edge between two triangles is locally Delaunay.
void make_delaunay(PolygonMesh& m, double scale) {
  const double eps = 1e-12 * std::pow(scale, 4);
  for (int pass = 0; pass < 1000; ++pass) {
    std::map<long long, int> owner;
    for (size_t t = 0; t < m.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) owner[edge_key(m.triangles[t][k], m.triangles[t][(k + 1) % 3])] = static_cast<int>(t);
    std::vector<bool> touched(m.triangles.size(), false);
    bool flipped = false;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      for (int k = 0; k < 3 && !touched[t]; ++k) {
        const int a = m.triangles[t][k], b = m.triangles[t][(k + 1) % 3], c = m.triangles[t][(k + 2) % 3];
        const auto it = owner.find(edge_key(b, a));
        if (it == owner.end()) continue;  // a polygon edge: constrained
        const auto u = static_cast<size_t>(it->second);
        if (touched[u]) continue;
        int d = -1;
        for (int j = 0; j < 3; ++j)
          if (m.triangles[u][j] != a && m.triangles[u][j] != b) d = m.triangles[u][j];
        const auto& P = m.points;
        if (incircle(P[static_cast<size_t>(a)], P[static_cast<size_t>(b)], P[static_cast<size_t>(c)],
                     P[static_cast<size_t>(d)]) <= eps)
          continue;
        // The quad a, d, b, c is convex here (d inside the circumcircle); flip a-b to c-d.
        if (orient(P[static_cast<size_t>(a)], P[static_cast<size_t>(d)], P[static_cast<size_t>(c)]) <= 0 ||
            orient(P[static_cast<size_t>(d)], P[static_cast<size_t>(b)], P[static_cast<size_t>(c)]) <= 0)
          continue;
        m.triangles[t] = {a, d, c};
        m.triangles[u] = {d, b, c};
        touched[t] = touched[u] = true;
        flipped = true;
      }
    }
    if (!flipped) return;
  }
}

void ear_clip(PolygonMesh& m) {
  std::vector<int> ring(static_cast<size_t>(m.boundary));
  std::iota(ring.begin(), ring.end(), 0);
  const auto& P = m.points;
  auto pt = [&](int i) -> const Vector2d& { return P[static_cast<size_t>(i)]; };
  while (ring.size() > 3) {
    const size_t n = ring.size();
    size_t best = n;
    double best_q = -1.0;
    for (size_t i = 0; i < n; ++i) {
      const int a = ring[(i + n - 1) % n], b = ring[i], c = ring[(i + 1) % n];
      if (orient(pt(a), pt(b), pt(c)) <= 0) continue;
      bool empty = true;
      for (size_t j = 0; j < n && empty; ++j) {
        const int v = ring[j];
        if (v == a || v == b || v == c) continue;
        if (orient(pt(a), pt(b), pt(v)) >= 0 && orient(pt(b), pt(c), pt(v)) >= 0 && orient(pt(c), pt(a), pt(v)) >= 0)
          empty = false;
      }
      if (!empty) continue;
      const double q = min_angle(pt(a), pt(b), pt(c));
      if (q > best_q) {
        best_q = q;
        best = i;
      }
    }
    SCULPTOR_CHECK(best < n, NumericalError, "mesh_polygon: no ear among {} points (polygon not simple)", n);
    m.triangles.push_back({ring[(best + n - 1) % n], ring[best], ring[(best + 1) % n]});
    ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(best));
  }
  m.triangles.push_back({ring[0], ring[1], ring[2]});
}

Eigen::SparseMatrix<double> graph_laplacian(const std::vector<std::array<int, 3>>& triangles, int n) {
  std::vector<Eigen::Triplet<double>> trip;
  std::map<long long, bool> seen;
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = std::min(t[k], t[(k + 1) % 3]), b = std::max(t[k], t[(k + 1) % 3]);
      if (!seen.emplace(edge_key(a, b), true).second) continue;
      trip.emplace_back(a, b, -1.0);
      trip.emplace_back(b, a, -1.0);
      trip.emplace_back(a, a, 1.0);
      trip.emplace_back(b, b, 1.0);
    }
  Eigen::SparseMatrix<double> L(n, n);
  L.setFromTriplets(trip.begin(), trip.end());
  return L;
}

}  // namespace

double signed_area(const std::vector<Vector2d>& polygon) {
  double a = 0.0;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const Vector2d& p = polygon[i];
    const Vector2d& q = polygon[(i + 1) % polygon.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

bool polygon_is_simple(const std::vector<Vector2d>& polygon) {
  const size_t n = polygon.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      if (j == i + 1 || (i == 0 && j == n - 1)) continue;
      const Vector2d &a = polygon[i], &b = polygon[(i + 1) % n], &c = polygon[j], &d = polygon[(j + 1) % n];
      const double d1 = orient(c, d, a), d2 = orient(c, d, b), d3 = orient(a, b, c), d4 = orient(a, b, d);
      if (d1 * d2 <= 0 && d3 * d4 <= 0) return false;
    }
  return true;
}

PolygonMesh mesh_polygon(const std::vector<Vector2d>& polygon, double edge, int smoothing_rounds) {
  SCULPTOR_CHECK(polygon.size() >= 3, InvalidArgument, "mesh_polygon: {} points, need 3", polygon.size());
  SCULPTOR_CHECK(signed_area(polygon) > 0, InvalidArgument, "mesh_polygon: the polygon is not counter-clockwise");
  PolygonMesh m;
  m.points = polygon;
  m.boundary = static_cast<int>(polygon.size());
  double perimeter = 0.0;
  for (size_t i = 0; i < polygon.size(); ++i) perimeter += (polygon[(i + 1) % polygon.size()] - polygon[i]).norm();
  if (edge <= 0) edge = perimeter / static_cast<double>(polygon.size());
  ear_clip(m);
  make_delaunay(m, edge);
  const double max_area = std::sqrt(3.0) / 4.0 * edge * edge;
  for (int round = 0; round < 64; ++round) {
    const size_t nt = m.triangles.size();
    bool inserted = false;
    for (size_t t = 0; t < nt; ++t) {
      const auto [a, b, c] = m.triangles[t];
      const Vector2d &pa = m.points[static_cast<size_t>(a)], &pb = m.points[static_cast<size_t>(b)],
                     &pc = m.points[static_cast<size_t>(c)];
      if (0.5 * orient(pa, pb, pc) <= max_area) continue;
      const int v = static_cast<int>(m.points.size());
      m.points.push_back((pa + pb + pc) / 3.0);
      m.triangles[t] = {a, b, v};
      m.triangles.push_back({b, c, v});
      m.triangles.push_back({c, a, v});
      inserted = true;
    }
    make_delaunay(m, edge);
    if (!inserted) break;
  }
  for (int round = 0; round < smoothing_rounds; ++round) {
    const size_t n = m.points.size();
    std::vector<std::vector<int>> around(n);  // incident triangles
    std::vector<Vector2d> sum(n, Vector2d::Zero());
    std::vector<int> count(n, 0);
    for (size_t t = 0; t < m.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const auto v = static_cast<size_t>(m.triangles[t][k]);
        around[v].push_back(static_cast<int>(t));
        // Each neighbour is seen from two triangles in a disk's interior: the mean is unbiased.
        sum[v] += m.points[static_cast<size_t>(m.triangles[t][(k + 1) % 3])] +
                  m.points[static_cast<size_t>(m.triangles[t][(k + 2) % 3])];
        count[v] += 2;
      }
    for (size_t v = static_cast<size_t>(m.boundary); v < n; ++v) {
      if (count[v] == 0) continue;
      const Vector2d old = m.points[v];
      m.points[v] = sum[v] / count[v];
      bool ok = true;
      for (int t : around[v]) {
        const auto& tri = m.triangles[static_cast<size_t>(t)];
        if (orient(m.points[static_cast<size_t>(tri[0])], m.points[static_cast<size_t>(tri[1])],
                   m.points[static_cast<size_t>(tri[2])]) <= 1e-3 * edge * edge)
          ok = false;
      }
      if (!ok) m.points[v] = old;
    }
    make_delaunay(m, edge);
  }
  return m;
}

Eigen::MatrixXd harmonic_weights(const std::vector<std::array<int, 3>>& triangles, int num_points, int boundary) {
  const int ni = num_points - boundary;
  if (ni <= 0) return Eigen::MatrixXd(0, boundary);
  const Eigen::SparseMatrix<double> L = graph_laplacian(triangles, num_points);
  const Eigen::SparseMatrix<double> Lii = L.bottomRightCorner(ni, ni);
  const Eigen::MatrixXd Lib = Eigen::MatrixXd(L.bottomLeftCorner(ni, boundary));
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(Lii);
  SCULPTOR_CHECK(solver.info() == Eigen::Success, NumericalError,
                 "harmonic_weights: the patch Laplacian is singular ({} interior points)", ni);
  const Eigen::MatrixXd W = solver.solve(-Lib);
  SCULPTOR_CHECK(W.allFinite(), NumericalError, "harmonic_weights: not finite");
  return W;
}

Eigen::VectorXd bubble(const std::vector<std::array<int, 3>>& triangles, int num_points, int boundary) {
  Eigen::VectorXd u = Eigen::VectorXd::Zero(num_points);
  const int ni = num_points - boundary;
  if (ni <= 0) return u;
  const Eigen::SparseMatrix<double> L = graph_laplacian(triangles, num_points);
  const Eigen::SparseMatrix<double> Lii = L.bottomRightCorner(ni, ni);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(Lii);
  SCULPTOR_CHECK(solver.info() == Eigen::Success, NumericalError, "bubble: the patch Laplacian is singular");
  u.tail(ni) = solver.solve(Eigen::VectorXd::Ones(ni));
  const double top = u.maxCoeff();
  SCULPTOR_CHECK(top > 0 && u.allFinite(), NumericalError, "bubble: no positive solution");
  return u / top;
}

}  // namespace sculptor::templates::detail
