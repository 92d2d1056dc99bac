#include "sculptor/core/surface_distance.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor {
namespace {

// Distance from every row of `from` to its nearest row of `to`.
Eigen::VectorXd nearest_point_distances(const Eigen::MatrixX3d& from, const PointIndex& to,
                                        int threads) {
  const auto n = static_cast<int>(from.rows());
  Eigen::VectorXd d(n);
#pragma omp parallel for num_threads(thread_count(threads)) schedule(static)
  for (int i = 0; i < n; ++i) {
    double d2 = 0;
    to.nearest(from.row(i).transpose(), &d2);
    d(i) = std::sqrt(d2);
  }
  return d;
}

}  // namespace

DistanceStats distance_stats(const Eigen::VectorXd& d) {
  SCULPTOR_CHECK(d.allFinite(), InvalidArgument, "distance_stats: {} distances, not all finite",
                 d.size());
  DistanceStats s;
  s.count = static_cast<int>(d.size());
  if (d.size() == 0) return s;
  std::vector<double> v(d.data(), d.data() + d.size());
  std::sort(v.begin(), v.end());
  s.mean_mm = d.mean();
  s.rms_mm = std::sqrt(d.squaredNorm() / static_cast<double>(d.size()));
  s.median_mm = v[v.size() / 2];
  s.p95_mm = v[std::min(v.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(v.size())))];
  s.max_mm = v.back();
  return s;
}

Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriangleBvh& surface,
                                  int threads) {
  const auto n = static_cast<int>(points.rows());
  Eigen::VectorXd d(n);
#pragma omp parallel for num_threads(thread_count(threads)) schedule(static)
  for (int i = 0; i < n; ++i) d(i) = surface.closest_point(points.row(i).transpose()).distance;
  return d;
}

Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriMesh& surface,
                                  int threads) {
  SCULPTOR_CHECK(surface.num_faces() > 0, InvalidArgument,
                 "surface_distances: the surface has no triangles ({} vertices)",
                 surface.num_vertices());
  return surface_distances(points, TriangleBvh(surface.V, surface.F), threads);
}

DistanceStats symmetric_surface_distance(const TriMesh& a, const TriMesh& b, int threads) {
  const Eigen::VectorXd ab = surface_distances(a.V, b, threads);
  const Eigen::VectorXd ba = surface_distances(b.V, a, threads);
  Eigen::VectorXd d(ab.size() + ba.size());
  d << ab, ba;
  return distance_stats(d);
}

Eigen::VectorXd pointwise_distances(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  SCULPTOR_CHECK(a.rows() == b.rows(), InvalidArgument, "pointwise_distances: {} rows against {}",
                 a.rows(), b.rows());
  // A loop, not rowwise().norm(): GCC 12 flags Eigen's AVX-512 sqrt packet as uninitialised.
  Eigen::VectorXd d(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) d(i) = (a.row(i) - b.row(i)).norm();
  return d;
}

ChamferHausdorff chamfer_hausdorff(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b,
                                   int threads) {
  SCULPTOR_CHECK(a.rows() > 0 && b.rows() > 0, InvalidArgument,
                 "chamfer_hausdorff: empty point set ({} and {} points)", a.rows(), b.rows());
  SCULPTOR_CHECK(a.allFinite() && b.allFinite(), InvalidArgument,
                 "chamfer_hausdorff: non-finite coordinates");
  const Eigen::VectorXd ab = nearest_point_distances(a, PointIndex(b), threads);
  const Eigen::VectorXd ba = nearest_point_distances(b, PointIndex(a), threads);
  return {0.5 * (ab.mean() + ba.mean()), std::max(ab.maxCoeff(), ba.maxCoeff())};
}

}  // namespace sculptor
