#pragma once
// Self-intersections of a triangle mesh: pairs of triangles that share no vertex and intersect
// (touching counts), found with an AABB tree over the triangles and Moller's triangle-triangle
// test (T. Moller, "A fast triangle-triangle intersection test", JGT 2(2), 1997), the coplanar
// case included. Triangles that share a vertex are never tested (neighbours always touch).
#include <utility>
#include <vector>

#include "sculptor/core/mesh.hpp"

namespace sculptor {

// Exact test of two triangles (p0, p1, p2) and (q0, q1, q2); true when they share a point.
bool triangles_intersect(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                         const Eigen::Vector3d& q0, const Eigen::Vector3d& q1, const Eigen::Vector3d& q2);

// The intersecting pairs (i < j, ascending), at most max_pairs of them (< 0: all).
std::vector<std::pair<int, int>> self_intersecting_pairs(const TriMesh& mesh, int max_pairs = -1);
// Their number (0 for an embedded surface).
int count_self_intersections(const TriMesh& mesh);

// Pulls crossing surfaces apart: the vertices of every intersecting triangle pair move step_mm
// against their vertex normals (into their own side), repeated until no pair is left or
// max_steps is reached. For surfaces that touch themselves by a little (closed lips, a lid on
// the eyeball): a fold is not undone this way. Returns the pairs left (0 = embedded) and
// reports the steps taken and the largest vertex move.
struct SeparationReport {
  int pairs_first = 0;
  int pairs_left = 0;
  int steps = 0;
  double max_move_mm = 0.0;
};
SeparationReport separate_self_intersections(TriMesh& mesh, double step_mm = 0.05, int max_steps = 60);

}  // namespace sculptor
