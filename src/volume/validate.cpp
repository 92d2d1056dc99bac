#include "sculptor/volume/validate.hpp"

#include <nanoflann.hpp>

#include <Eigen/Geometry>
#include <array>

#include <algorithm>
#include <limits>
#include <map>
#include <memory>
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
  // Exact: k-d trees over triangle centroids, each triangle within r_f of its centroid. A first
  // bound `best` from the nearest centroids, then every triangle whose centroid lies within
  // best + r_f is tested. Triangles are grouped by r_f (powers of two), one tree per group, so
  // a few large triangles do not widen the search among the many small ones. (Testing only the
  // triangles around the nearest vertices, as before, missed large triangles and overestimated
  // distances to coarse meshes by up to 5 mm.)
  const int nf = mesh.num_faces();
  std::vector<double> radius(static_cast<std::size_t>(nf));
  Eigen::MatrixX3d centroid(nf, 3);
  double r_min = std::numeric_limits<double>::infinity();
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d c =
        (mesh.V.row(mesh.F(f, 0)) + mesh.V.row(mesh.F(f, 1)) + mesh.V.row(mesh.F(f, 2))).transpose() / 3.0;
    centroid.row(f) = c.transpose();
    double r = 0;
    for (int k = 0; k < 3; ++k) r = std::max(r, (mesh.V.row(mesh.F(f, k)).transpose() - c).norm());
    radius[static_cast<std::size_t>(f)] = r;
    if (r > 0) r_min = std::min(r_min, r);
  }
  if (!std::isfinite(r_min)) r_min = 1.0;
  struct Group {
    std::vector<int> faces;
    Eigen::MatrixX3d c;
    double r_max = 0;
  };
  std::map<int, Group> groups;
  for (int f = 0; f < nf; ++f) {
    const double r = radius[static_cast<std::size_t>(f)];
    Group& g = groups[r <= r_min ? 0 : static_cast<int>(std::ceil(std::log2(r / r_min)))];
    g.faces.push_back(f);
    g.r_max = std::max(g.r_max, r);
  }
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixX3d, 3, nanoflann::metric_L2_Simple>;
  std::vector<const Group*> gs;
  std::vector<std::unique_ptr<Tree>> trees;
  for (auto& [key, g] : groups) {
    g.c.resize(static_cast<Eigen::Index>(g.faces.size()), 3);
    for (std::size_t n = 0; n < g.faces.size(); ++n) g.c.row(static_cast<Eigen::Index>(n)) = centroid.row(g.faces[n]);
    gs.push_back(&g);
    trees.push_back(std::make_unique<Tree>(3, std::cref(g.c), 16));
  }
  auto tri = [&](const Eigen::Vector3d& p, int f) {
    return point_triangle(p, mesh.V.row(mesh.F(f, 0)).transpose(), mesh.V.row(mesh.F(f, 1)).transpose(),
                          mesh.V.row(mesh.F(f, 2)).transpose());
  };
  std::vector<double> d(static_cast<std::size_t>(points.rows()));
#pragma omp parallel for schedule(dynamic, 256)
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    constexpr std::size_t k = 4;
    std::array<Eigen::Index, k> ids;
    std::array<double, k> d2;
    const Eigen::Vector3d p = points.row(i).transpose();
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t t = 0; t < trees.size(); ++t) {
      const std::size_t found = trees[t]->index->knnSearch(p.data(), k, ids.data(), d2.data());
      for (std::size_t n = 0; n < found; ++n) best = std::min(best, tri(p, gs[t]->faces[static_cast<std::size_t>(ids[n])]));
    }
    std::vector<std::pair<Eigen::Index, double>> near;
    for (std::size_t t = 0; t < trees.size(); ++t) {
      const double reach = best + gs[t]->r_max;
      near.clear();
      trees[t]->index->radiusSearch(p.data(), reach * reach, near, nanoflann::SearchParams(32, 0, false));
      for (const auto& [n, dc2] : near) {
        const int f = gs[t]->faces[static_cast<std::size_t>(n)];
        if (std::sqrt(dc2) - radius[static_cast<std::size_t>(f)] < best) best = std::min(best, tri(p, f));
      }
    }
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
