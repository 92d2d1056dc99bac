#include "sculptor/registration/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_index.hpp"
#include "threads.hpp"

namespace sculptor::registration {

DistanceStats distance_stats(const Eigen::VectorXd& d) {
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

Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriMesh& target,
                                  int threads) {
  const SurfaceIndex index(target);
  Eigen::VectorXd d(points.rows());
  const int n = static_cast<int>(points.rows());
#pragma omp parallel for num_threads(detail::thread_count(threads)) schedule(static)
  for (int i = 0; i < n; ++i) d(i) = index.closest_point(points.row(i).transpose()).distance;
  return d;
}

Eigen::VectorXd pointwise_distances(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  SCULPTOR_CHECK(a.rows() == b.rows(), InvalidArgument,
                 "pointwise_distances: {} rows against {}", a.rows(), b.rows());
  // A loop, not rowwise().norm(): GCC 12 flags Eigen's AVX-512 sqrt packet as uninitialised.
  Eigen::VectorXd d(a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) d(i) = (a.row(i) - b.row(i)).norm();
  return d;
}

}  // namespace sculptor::registration
