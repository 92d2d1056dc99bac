#pragma once
// Comparing segmented surfaces with ground-truth meshes (docs/ct-validation.md). The distances
// themselves (exact point-to-surface, symmetric surface distance, DistanceStats) are core's
// (core/surface_distance.hpp).
#include "sculptor/core/mesh.hpp"

namespace sculptor::volume {

// Fraction of the ground-truth surface area whose nearest segmented surface is `own` (rather
// than `other`): per ground-truth triangle centroid, area-weighted.
double labelled_area_fraction(const TriMesh& ground_truth, const TriMesh& own, const TriMesh& other);

// Edges not shared by exactly two triangles (0 for a closed manifold mesh).
int non_manifold_or_boundary_edges(const TriMesh& mesh);

}  // namespace sculptor::volume
