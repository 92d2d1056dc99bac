#pragma once
// Meshes made in code for the render tests.
#include <cmath>
#include <map>
#include <utility>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor::test {

// Subdivided icosahedron, outward counter-clockwise faces.
inline TriMesh icosphere(int subdivisions, double radius,
                         const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  return icosphere_mesh(subdivisions, radius, centre);
}

// Axis-aligned box with 12 outward triangles.
inline TriMesh box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return box_mesh(lo, hi);
}

// A (nx+1) x (ny+1) vertex grid in the XY plane over [-half, half]^2, facing +Z, with
// z = height(x, y).
template <class Height>
TriMesh grid(int nx, int ny, double half, Height&& height) {
  TriMesh m;
  m.V.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      const double x = -half + 2 * half * i / nx, y = -half + 2 * half * j / ny;
      m.V.row(j * (nx + 1) + i) << x, y, height(x, y);
    }
  }
  m.F.resize(2 * nx * ny, 3);
  int k = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      m.F.row(k++) << a, b, d;
      m.F.row(k++) << a, d, c;
    }
  }
  return m;
}

inline TriMesh flat_grid(int n, double half) {
  return grid(n, n, half, [](double, double) { return 0.0; });
}

}  // namespace sculptor::test
