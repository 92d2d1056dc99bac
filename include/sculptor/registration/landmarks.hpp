#pragma once
// Points tied to a mesh's surface by barycentric coordinates: landmark transfer from a template
// to its registered copy (same triangles, moved vertices).
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/mesh.hpp"

namespace sculptor::registration {

struct SurfaceLocation {
  int face = -1;
  Eigen::Vector3d bary = Eigen::Vector3d::Zero();  // weights of F(face, 0..2), sum 1
};

// The closest point on `mesh` to each row of points.
std::vector<SurfaceLocation> locate_on_surface(const TriMesh& mesh, const Eigen::MatrixX3d& points);
// A location exactly at vertex v (first triangle that uses it); throws when no triangle does.
SurfaceLocation vertex_location(const Eigen::MatrixX3i& F, int vertex);
// Positions of the locations on vertices V with triangles F.
Eigen::MatrixX3d evaluate_locations(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F,
                                    const std::vector<SurfaceLocation>& locations);
// Landmarks picked on `from` (any points near its surface) carried to a mesh with from's
// triangles and vertices V_to.
Eigen::MatrixX3d transfer_landmarks(const TriMesh& from, const Eigen::MatrixX3d& V_to,
                                    const Eigen::MatrixX3d& points);

}  // namespace sculptor::registration
