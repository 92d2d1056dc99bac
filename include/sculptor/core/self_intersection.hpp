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

}  // namespace sculptor
