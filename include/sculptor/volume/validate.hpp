#pragma once
// Comparing segmented surfaces with ground-truth meshes (docs/ct-validation.md).
#include <vector>

#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"

namespace sculptor::volume {

struct DistanceStats {
  double mean = 0, p95 = 0, max = 0;
  int samples = 0;
};

// Distances (mm) from points to the nearest point of a triangle mesh (exact, for any triangle
// sizes: a k-d tree over triangle centroids bounded by each triangle's circumscribing radius).
std::vector<double> point_to_mesh_distances(const Eigen::MatrixX3d& points, const TriMesh& mesh);
DistanceStats distance_stats(std::vector<double> d);

// Symmetric surface distance: vertices of a to b and vertices of b to a, pooled.
DistanceStats surface_distance(const TriMesh& a, const TriMesh& b);

// Fraction of the ground-truth surface area whose nearest segmented surface is `own` (rather
// than `other`): per ground-truth triangle centroid, area-weighted.
double labelled_area_fraction(const TriMesh& ground_truth, const TriMesh& own, const TriMesh& other);

// Edges not shared by exactly two triangles (0 for a closed manifold mesh).
int non_manifold_or_boundary_edges(const TriMesh& mesh);

}  // namespace sculptor::volume
