#pragma once
// Simple closed meshes for fixtures, benchmarks and stand-in anatomy.
#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"

namespace sculptor {

// Axis-aligned box from lo to hi: 8 vertices, 12 triangles, outward (counter-clockwise) faces.
TriMesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

// Subdivided icosahedron on a sphere: 10 * 4^s + 2 vertices, outward faces.
TriMesh icosphere_mesh(int subdivisions, double radius,
                       const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());

}  // namespace sculptor
