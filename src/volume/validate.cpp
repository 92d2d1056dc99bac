#include "sculptor/volume/validate.hpp"

#include <nanoflann.hpp>

#include <Eigen/Geometry>
#include <array>

#include <algorithm>
#include <map>
#include <numeric>

#include "sculptor/core/error.hpp"

namespace sculptor::volume {
namespace {

// Distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection, 5.1.5).
double point_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

}  // namespace

std::vector<double> point_to_mesh_distances(const Eigen::MatrixX3d& points, const TriMesh& mesh) {
  SCULPTOR_CHECK(mesh.num_faces() > 0, InvalidArgument, "point_to_mesh_distances: empty mesh");
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixX3d, 3, nanoflann::metric_L2_Simple>;
  const Tree tree(3, std::cref(mesh.V), 16);
  std::vector<std::vector<int>> around(static_cast<std::size_t>(mesh.num_vertices()));
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) around[static_cast<std::size_t>(mesh.F(f, c))].push_back(f);
  std::vector<double> d(static_cast<std::size_t>(points.rows()));
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    constexpr std::size_t k = 12;
    std::array<Eigen::Index, k> ids;
    std::array<double, k> d2;
    const Eigen::Vector3d p = points.row(i).transpose();
    const std::size_t found = tree.index->knnSearch(p.data(), k, ids.data(), d2.data());
    double best = std::sqrt(d2[0]);
    for (std::size_t n = 0; n < found; ++n)
      for (int f : around[static_cast<std::size_t>(ids[n])])
        best = std::min(best, point_triangle(p, mesh.V.row(mesh.F(f, 0)).transpose(),
                                             mesh.V.row(mesh.F(f, 1)).transpose(),
                                             mesh.V.row(mesh.F(f, 2)).transpose()));
    d[static_cast<std::size_t>(i)] = best;
  }
  return d;
}

DistanceStats distance_stats(std::vector<double> d) {
  DistanceStats s;
  s.samples = static_cast<int>(d.size());
  if (d.empty()) return s;
  s.mean = std::accumulate(d.begin(), d.end(), 0.0) / static_cast<double>(d.size());
  const std::size_t q = std::min(d.size() - 1, static_cast<std::size_t>(0.95 * static_cast<double>(d.size())));
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(q), d.end());
  s.p95 = d[q];
  s.max = *std::max_element(d.begin(), d.end());
  return s;
}

DistanceStats surface_distance(const TriMesh& a, const TriMesh& b) {
  std::vector<double> d = point_to_mesh_distances(a.V, b);
  const std::vector<double> e = point_to_mesh_distances(b.V, a);
  d.insert(d.end(), e.begin(), e.end());
  return distance_stats(std::move(d));
}

double labelled_area_fraction(const TriMesh& gt, const TriMesh& own, const TriMesh& other) {
  Eigen::MatrixX3d c(gt.num_faces(), 3);
  Eigen::VectorXd area(gt.num_faces());
  for (int f = 0; f < gt.num_faces(); ++f) {
    const Eigen::Vector3d a = gt.V.row(gt.F(f, 0)), b = gt.V.row(gt.F(f, 1)), d = gt.V.row(gt.F(f, 2));
    c.row(f) = ((a + b + d) / 3).transpose();
    area(f) = 0.5 * (b - a).cross(d - a).norm();
  }
  if (own.num_faces() == 0) return 0.0;
  const std::vector<double> d_own = point_to_mesh_distances(c, own);
  std::vector<double> d_other(d_own.size(), 1e300);
  if (other.num_faces() > 0) d_other = point_to_mesh_distances(c, other);
  double good = 0;
  for (int f = 0; f < gt.num_faces(); ++f) good += d_own[f] <= d_other[f] ? area(f) : 0.0;
  return good / std::max(1e-300, area.sum());
}

int non_manifold_or_boundary_edges(const TriMesh& m) {
  std::map<std::pair<int, int>, int> count;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.F(f, c), b = m.F(f, (c + 1) % 3);
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  int bad = 0;
  for (const auto& [e, n] : count) bad += n != 2;
  return bad;
}

}  // namespace sculptor::volume
