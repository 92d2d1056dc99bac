#pragma once
// Private to render/: shading normals with sharp creases.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "sculptor/core/mesh.hpp"

namespace sculptor::detail {

// One unit normal per triangle corner, [F, 9] (corner k in columns 3k..3k+2). A corner's
// normal is the area-weighted sum of the normals of the triangles around its vertex that lie
// within crease_angle_deg of its own triangle: smooth across gentle bends, sharp across edges
// like a box's (and across a flip in orientation, which would otherwise cancel the normal).
// crease_angle_deg >= 180 gives plain area-weighted vertex normals. Degenerate corners get
// the zero vector.
Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> corner_normals(const TriMesh& mesh,
                                                                         double crease_angle_deg);

}  // namespace sculptor::detail
