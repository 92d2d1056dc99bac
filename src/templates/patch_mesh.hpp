#pragma once
// Private to the templates module: triangulated disks that close a boundary loop of a mesh.
//
// mesh_polygon: a constrained Delaunay triangulation of a simple 2D polygon with interior
// (Steiner) points, no point added on the polygon's edges: ear clipping (best ear first),
// Lawson flips, centroid insertion into every triangle larger than an equilateral one of the
// target edge length, flips again, then a few rounds of Laplacian smoothing of the interior
// points (a move that would turn a triangle is skipped) with flips after each.
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace sculptor::templates::detail {

struct PolygonMesh {
  std::vector<Eigen::Vector2d> points;    // the polygon's points (in its order), then interior
  std::vector<std::array<int, 3>> triangles;  // counter-clockwise
  int boundary = 0;                       // points[0..boundary) are the polygon
};

// `polygon`: simple, counter-clockwise, at least 3 points. `edge`: target edge length
// (0: the mean polygon edge). Throws NumericalError when the polygon cannot be triangulated
// (not simple).
PolygonMesh mesh_polygon(const std::vector<Eigen::Vector2d>& polygon, double edge = 0.0,
                         int smoothing_rounds = 8);

// Signed area (> 0 for counter-clockwise).
double signed_area(const std::vector<Eigen::Vector2d>& polygon);
// true when no two non-adjacent edges of the closed polygon touch.
bool polygon_is_simple(const std::vector<Eigen::Vector2d>& polygon);

// Harmonic weights on a disk mesh (uniform graph Laplacian): the row of interior vertex i
// (i >= boundary, numbered i - boundary) gives its value as a combination of the boundary
// values, W [n_interior, boundary]. Rows sum to 1.
Eigen::MatrixXd harmonic_weights(const std::vector<std::array<int, 3>>& triangles, int num_points,
                                 int boundary);
// Solution of L u = 1 on the interior, u = 0 on the boundary (uniform graph Laplacian),
// scaled to a maximum of 1: a bubble that is 0 on the loop and 1 at the patch's "centre".
Eigen::VectorXd bubble(const std::vector<std::array<int, 3>>& triangles, int num_points, int boundary);

}  // namespace sculptor::templates::detail
