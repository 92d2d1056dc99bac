#pragma once
// Residuals of a registration: distances from a registered mesh to the scan surface, and
// correspondence errors against a known ground truth.
#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"

namespace sculptor::registration {

struct DistanceStats {
  double mean_mm = 0, rms_mm = 0, median_mm = 0, p95_mm = 0, max_mm = 0;
  int count = 0;
};
DistanceStats distance_stats(const Eigen::VectorXd& distances_mm);

// Unsigned distance from every row of points to the closest point of target's surface.
Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriMesh& target,
                                  int threads = 0);
// Row-wise |a_i - b_i| (same row count).
Eigen::VectorXd pointwise_distances(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b);

}  // namespace sculptor::registration
