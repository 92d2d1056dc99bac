#pragma once
// Distances between a point set and a surface, between two surfaces and between two point
// sets, and one summary of them: what registration reports, CT validation checks and model
// evaluation tabulates. Point-to-surface distances are exact (the closest point of any
// triangle, TriangleBvh) and computed in parallel (OpenMP; threads = 0: all available).
#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/triangle_bvh.hpp"

namespace sculptor {

struct DistanceStats {
  double mean_mm = 0, rms_mm = 0, median_mm = 0, p95_mm = 0, max_mm = 0;
  int count = 0;
};
// Of a set of distances: all zero with count 0 for none; median = the upper middle value,
// p95 = the value at rank floor(0.95 n) of the sorted set. Throws InvalidArgument on a
// non-finite distance.
DistanceStats distance_stats(const Eigen::VectorXd& distances_mm);

// Unsigned distance from every row of points to the closest point of the surface.
Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriangleBvh& surface,
                                  int threads = 0);
// The same; throws InvalidArgument when the surface has no triangles.
Eigen::VectorXd surface_distances(const Eigen::MatrixX3d& points, const TriMesh& surface,
                                  int threads = 0);
// Symmetric surface distance: a's vertices to b's surface and b's vertices to a's, pooled.
DistanceStats symmetric_surface_distance(const TriMesh& a, const TriMesh& b, int threads = 0);

// Row-wise |a_i - b_i| (same row count): errors of corresponding points.
Eigen::VectorXd pointwise_distances(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b);

// Between two point sets (e.g. the vertices of two meshes not in correspondence), nearest
// neighbours by a kd-tree: Chamfer = the mean of the two directed mean nearest distances,
// Hausdorff = the larger directed maximum. Vertex-to-vertex, so both overestimate the surface
// distances on coarse meshes (symmetric_surface_distance is the exact one).
struct ChamferHausdorff {
  double chamfer_mm = 0;
  double hausdorff_mm = 0;
};
ChamferHausdorff chamfer_hausdorff(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b,
                                   int threads = 0);

}  // namespace sculptor
