#pragma once
// Private checks shared by the mesh writers and readers, so that every format rejects the same
// inconsistent meshes with the same message.
#include <filesystem>
#include <vector>

#include "sculptor/core/mesh.hpp"

namespace sculptor::io::detail {

// Throws InvalidArgument naming `path` and the first offending row when `mesh` is not
// self-consistent: non-finite values, indices out of range, attribute row counts that do not
// match, groups out of order. Writers call it before producing a single byte.
void check_mesh_for_write(const TriMesh& mesh, const std::filesystem::path& path);

// Per-vertex attributes: one row per vertex, and either no corner indices or corner indices
// equal to F (as an OBJ written from such a mesh reads back).
bool has_per_vertex_normals(const TriMesh& mesh);
bool has_per_vertex_uvs(const TriMesh& mesh);

// Appends the fan triangulation (c0,c1,c2), (c0,c2,c3), ... of one polygon.
void append_fan(const std::vector<int>& corners, std::vector<int>& triangles);

// Moves a flat list of triangle corners into an n x 3 matrix.
Eigen::MatrixX3i to_faces(const std::vector<int>& triangles);
Eigen::MatrixX3d to_rows3(const std::vector<double>& values);

}  // namespace sculptor::io::detail
